import pytest
import torch

from agrl.modules import ArchivePlanner, WaypointFollower

# explored states along y = 0 from x = 0 to 200, 5 units apart
LINE = torch.stack([torch.arange(0.0, 201.0, 5.0), torch.zeros(41)], dim=-1)


def _tracker(replan_distance=40.0):
    planner = ArchivePlanner(LINE, link_radius=6.0, spacing=25.0)
    return WaypointFollower(10.0, planner, replan_distance)


def _xy(*xs):
    return torch.tensor([[x, 0.0] for x in xs])


def test_waypoints_stay_until_reached_and_the_target_is_kept():
    tracker = _tracker()
    target = _xy(100.0)
    path = [0.0, 5.0, 16.0, 30.0, 41.0, 70.0, 95.0, 100.0, 120.0]
    current = [
        tracker(_xy(x), target, first=torch.tensor([i == 0]))[0, 0].item()
        for i, x in enumerate(path)
    ]
    # a waypoint within 10 units is passed; the carrot of next_waypoints would move on at once
    assert current == [25.0, 25.0, 50.0, 50.0, 75.0, 100.0, 100.0, 100.0, 100.0]


def test_a_stray_robot_is_planned_again_from_where_it_is():
    tracker = _tracker(replan_distance=40.0)
    targets = _xy(150.0, 150.0)
    first = torch.tensor([True, True])
    assert tracker(_xy(0.0, 0.0), targets, first).tolist() == [[25.0, 0.0], [25.0, 0.0]]
    # the second robot jumps to x = 120: 95 units from its waypoint, more than 40
    assert tracker(_xy(5.0, 120.0), targets, ~first).tolist() == [[25.0, 0.0], [145.0, 0.0]]
    # a new episode plans every robot afresh, from its state
    assert tracker(_xy(100.0, 0.0), targets, first).tolist() == [[125.0, 0.0], [25.0, 0.0]]


def test_a_new_batch_size_plans_every_robot():
    tracker = _tracker()
    tracker(_xy(0.0), _xy(100.0), first=torch.tensor([True]))
    waypoints = tracker(_xy(50.0, 0.0, 150.0), _xy(100.0, 100.0, 0.0), torch.zeros(3, dtype=bool))
    assert waypoints[:, 0].tolist() == [75.0, 25.0, 125.0]


def test_bad_radii_are_refused():
    planner = ArchivePlanner(LINE, link_radius=6.0, spacing=25.0)
    with pytest.raises(ValueError, match="reach_radius must be positive"):
        WaypointFollower(0.0, planner, 10.0)
    with pytest.raises(ValueError, match=r"replan_distance must be >= reach_radius \(10.0\)"):
        WaypointFollower(10.0, planner, 5.0)
