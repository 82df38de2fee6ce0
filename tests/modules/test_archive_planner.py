import pytest
import torch

from agrl.modules import ArchivePlanner
from agrl.modules.plan import archive_planner


def _around_a_square():
    """Explored points on a 0.5 grid of [0, 4]^2 with the open square (1, 3)^2 unexplored."""
    axis = torch.arange(0.0, 4.5, 0.5)
    grid = torch.cartesian_prod(axis, axis)
    return grid[~((grid > 1) & (grid < 3)).all(-1)]


def test_waypoints_go_around_unexplored_space_and_end_at_the_target():
    planner = ArchivePlanner(_around_a_square(), link_radius=0.6, spacing=1.0)
    starts = torch.tensor([[0.0, 2.0], [0.0, 0.0]])
    targets = torch.tensor([[4.0, 2.0], [0.0, 1.0]])
    waypoints = planner.plan(starts, targets)

    assert waypoints.shape[0] == 2 and waypoints.shape[-1] == 2
    assert torch.equal(waypoints[:, -1], targets)
    assert not ((waypoints > 1.01) & (waypoints < 2.99)).all(-1).any()  # none inside the square
    legs = torch.cat((starts[:, None], waypoints), 1).diff(dim=1).norm(dim=-1)
    assert legs.max() <= 1.0 + 1e-6  # consecutive waypoints at most `spacing` apart
    assert legs[0].sum() >= 4.0 + 2 * 1.0 - 1e-6  # the detour: around, not the straight 4
    # the short path is padded with its target
    assert torch.equal(waypoints[1], targets[1].expand_as(waypoints[1]))


def test_a_target_outside_the_explored_component_is_headed_for_straight():
    points = torch.tensor([[0.0, 0.0], [0.5, 0.0], [10.0, 0.0], [10.5, 0.0]])
    planner = ArchivePlanner(points, link_radius=1.0, spacing=100.0)
    waypoints = planner.plan(torch.tensor([[0.0, 0.0]]), torch.tensor([[10.5, 0.0]]))
    assert waypoints.tolist() == [[[10.5, 0.0]]]


@pytest.mark.parametrize(
    ("points", "link_radius", "spacing", "match"),
    [
        (torch.zeros(1, 2), 1.0, 1.0, "cells >= 2"),
        (torch.tensor([[0.0, float("nan")], [1.0, 1.0]]), 1.0, 1.0, "non-finite"),
        (torch.zeros(3, 2), 0.0, 1.0, "positive"),
        (torch.zeros(3, 2), 1.0, -1.0, "spacing must be positive"),
    ],
)
def test_bad_planner_arguments_are_named(points, link_radius, spacing, match):
    with pytest.raises(ValueError, match=match):
        ArchivePlanner(points, link_radius, spacing)
    with pytest.raises(ValueError, match="clearance_weight must be >= 0"):
        ArchivePlanner(torch.rand(3, 2), 1.0, 1.0, clearance_weight=-1.0)


def test_paths_keep_to_densely_explored_space():
    """Start and target on the border of an explored hall: without the clearance cost the
    path runs along the border, with it through the hall's densely explored interior."""
    axis = torch.arange(0.0, 10.5, 0.5)
    hall = torch.cartesian_prod(axis, axis)
    starts, targets = torch.tensor([[0.0, 0.0]]), torch.tensor([[10.0, 0.0]])
    plain = ArchivePlanner(hall, 0.8, 0.5, clearance_radius=2.0, clearance_weight=0.0)
    careful = ArchivePlanner(hall, 0.8, 0.5, clearance_radius=2.0, clearance_weight=20.0)
    assert plain.plan(starts, targets)[0, :, 1].max() <= 0.5  # along the edge y = 0
    assert careful.plan(starts, targets)[0, :, 1].max() >= 1.5  # away from the edge


def test_starts_and_targets_of_the_wrong_shape_are_refused():
    planner = ArchivePlanner(_around_a_square(), link_radius=0.6, spacing=1.0)
    with pytest.raises(ValueError, match=r"must both be \[n, 2\]"):
        planner.plan(torch.zeros(2, 2), torch.zeros(3, 2))


def test_the_next_waypoint_lies_spacing_along_the_detour():
    planner = ArchivePlanner(_around_a_square(), link_radius=0.6, spacing=1.0, clearance_weight=0)
    starts = torch.tensor([[0.0, 2.0], [0.0, 0.0]])
    targets = torch.tensor([[4.0, 2.0], [4.0, 4.0]])
    waypoints = planner.next_waypoints(starts, targets)
    travelled = (waypoints - starts).norm(dim=-1)
    assert ((travelled >= 1.0 - 1e-6) & (travelled <= 1.0 + 0.6)).all()
    assert not ((waypoints > 1.01) & (waypoints < 2.99)).all(-1).any()  # none inside the square
    # it is a point of the planned path: one link at most from plan()'s first waypoint
    assert ((waypoints - planner.plan(starts, targets)[:, 0]).norm(dim=-1) <= 0.6).all()
    # hopping from waypoint to waypoint gets there, around the square: about 6 hops of 1
    position = starts
    for _ in range(8):
        position = planner.next_waypoints(position, targets)
        assert not ((position > 1.01) & (position < 2.99)).all(-1).any()
    assert torch.equal(position, targets)


def test_a_target_nearer_than_spacing_or_out_of_reach_is_its_own_waypoint():
    points = torch.tensor([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [10.0, 0.0], [10.5, 0.0]])
    planner = ArchivePlanner(points, link_radius=0.6, spacing=2.0)
    starts = torch.tensor([[0.0, 0.0], [0.1, 0.0], [10.5, 0.0]])
    targets = torch.tensor([[0.9, 0.1], [10.0, 0.0], [10.5, 0.0]])
    assert torch.equal(planner.next_waypoints(starts, targets), targets)


def test_too_large_an_archive_for_the_next_hop_table_is_refused(monkeypatch):
    monkeypatch.setattr(archive_planner, "MAX_TABLE_CELLS", 10)
    planner = ArchivePlanner(_around_a_square(), link_radius=0.6, spacing=1.0)
    with pytest.raises(ValueError, match=r"all pairs of the \d+ archive cells; at most 10"):
        planner.next_waypoints(torch.zeros(1, 2), torch.ones(1, 2))
    with pytest.raises(ValueError, match=r"must both be \[n, 2\]"):
        planner.next_waypoints(torch.zeros(2, 2), torch.zeros(3, 2))
