import pytest
import torch
from tensordict import TensorDict

from agrl.modules import ArchivePlanner, GeodesicFeatures, GeodesicReward


def _around_a_square(**clearance):
    """A planner over a 0.5 grid of [0, 4]^2 with the open square (1, 3)^2 unexplored."""
    axis = torch.arange(0.0, 4.5, 0.5)
    grid = torch.cartesian_prod(axis, axis)
    points = grid[~((grid > 1) & (grid < 3)).all(-1)]
    clearance = {"clearance_weight": 0.0, **clearance}
    return ArchivePlanner(points, link_radius=0.6, spacing=1.0, **clearance)


def test_distances_go_round_unexplored_space():
    planner = _around_a_square()
    starts = torch.tensor([[0.0, 2.0], [0.1, 0.1], [0.2, 4.1], [1.0, 1.0]])
    targets = torch.tensor([[4.0, 2.0], [0.0, 0.0], [0.0, 4.0], [1.0, 1.5]])
    distances = planner.distances(starts, targets)
    # round the square (6 along the grid), not through it (4); within one cell: straight
    expected = torch.tensor([6.0, 0.02**0.5, 0.05**0.5, 0.5])
    assert torch.allclose(distances, expected, atol=1e-5)
    # any leading shape, the same numbers
    assert torch.allclose(
        planner.distances(starts.view(2, 2, 2), targets.view(2, 2, 2)).flatten(), distances
    )
    # links through sparse cells (against unexplored space) cost more
    costly = _around_a_square(clearance_radius=0.6, clearance_weight=5.0)
    assert costly.distances(starts, targets)[0] > 6.0


def test_a_greedy_descent_on_the_distance_reaches_every_target_round_an_obstacle():
    # An archive's cells are irregular: a jittered grid of [0, 4]^2 without the square (1, 3)^2.
    generator = torch.Generator().manual_seed(0)
    axis = torch.arange(0.0, 4.01, 0.25)
    grid = torch.cartesian_prod(axis, axis)
    grid = grid + 0.08 * torch.randn(grid.shape, generator=generator)

    def free(points):
        return ~((points > 1) & (points < 3)).all(-1)

    planner = ArchivePlanner(grid[free(grid)], link_radius=0.45, spacing=1.0, clearance_weight=0)
    ends = torch.rand(400, 2, generator=generator) * 4
    ends = ends[free(ends)][:120]
    position, targets = ends[:60].clone(), ends[60:]
    angles = torch.arange(16) * torch.pi / 8
    moves = torch.cat((torch.zeros(1, 2), 0.2 * torch.stack((angles.cos(), angles.sin()), -1)))
    for _ in range(60):  # each point takes the free move of 0.2 that lowers the distance most
        candidates = position[:, None] + moves
        distance = planner.distances(candidates, targets[:, None].expand_as(candidates))
        best = torch.where(free(candidates), distance, torch.inf).argmin(-1)
        position = candidates[torch.arange(len(position)), best]
    # no local minimum on the way: every walk ends within a move of its target
    assert (position - targets).norm(dim=-1).max() <= 0.2


def test_a_pair_in_two_components_gets_the_largest_finite_distance():
    points = torch.tensor([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [10.0, 0.0], [10.5, 0.0]])
    planner = ArchivePlanner(points, link_radius=0.6, spacing=1.0, clearance_weight=0.0)
    distances = planner.distances(torch.tensor([[0.0, 0.0], [0.0, 0.0]]), points[[2, 4]])
    assert distances.tolist() == pytest.approx([1.0, 1.0])


def test_the_direction_of_a_way_leads_down_its_distance_round_the_obstacle():
    planner = _around_a_square()
    generator = torch.Generator().manual_seed(1)
    ends = torch.rand(600, 2, generator=generator) * 4
    ends = ends[~((ends > 1.1) & (ends < 2.9)).all(-1)][:400]
    starts, targets = ends[:200], ends[200:]
    distance, direction = planner.distances_and_directions(starts, targets)
    assert torch.equal(distance, planner.distances(starts, targets))
    assert torch.allclose(direction.norm(dim=-1), torch.ones(200), atol=1e-5)
    # a short step along it shortens the way by about its length (the distance's slope is 1)
    gain = distance - planner.distances(starts + 0.05 * direction, targets)
    assert (gain > 0.04).float().mean() > 0.95
    # from (0, 2.1), round the square to (4, 2.1): up the west side, the shorter way
    _, up = planner.distances_and_directions(torch.tensor([[0.0, 2.1]]), torch.tensor([[4.0, 2.1]]))
    assert up[0, 1] > 0.9
    # any leading shape
    _, shaped = planner.distances_and_directions(starts.view(20, 10, 2), targets.view(20, 10, 2))
    assert torch.equal(shaped.reshape(200, 2), direction)


def test_critic_features_are_the_distance_and_the_direction_in_the_robots_frame():
    planner = _around_a_square()
    generator = torch.Generator().manual_seed(2)
    n = 64
    where, after = (
        torch.rand(n, 2, generator=generator) * 4,
        torch.rand(n, 2, generator=generator) * 4,
    )
    heading, turned = (torch.rand(2, n, 1, generator=generator) * 2 - 1) * torch.pi
    goal = torch.tensor([[4.0, 2.0]]).expand(n, 2)
    batch = TensorDict(
        {
            "achieved_goal": where,
            "state": torch.cat((where, heading), -1),
            "goal_state": goal,
            "next": {"achieved_goal": after, "state": torch.cat((after, turned), -1)},
        },
        batch_size=[n],
    )
    features = GeodesicFeatures(planner.distances_and_directions, scale=8.0)
    assert set(features.keys) <= set(batch.keys(True))
    features(batch)
    for prefix, xy, theta in (((), where, heading), (("next",), after, turned)):
        distance, direction = planner.distances_and_directions(xy, goal)
        observed = batch[(*prefix, "geodesic_features")]
        assert torch.allclose(observed[:, 0], distance / 8.0)
        # turned back by the heading, the robot-frame direction is the world-frame one
        cos, sin = theta.cos().squeeze(-1), theta.sin().squeeze(-1)
        forward, left = observed[:, 1], observed[:, 2]
        world = torch.stack((cos * forward - sin * left, sin * forward + cos * left), -1)
        assert torch.allclose(world, direction, atol=1e-5)
    with pytest.raises(ValueError, match="scale must be positive"):
        GeodesicFeatures(planner.distances_and_directions, scale=0.0)


def test_distances_of_mismatched_shapes_are_refused():
    with pytest.raises(ValueError, match=r"must have one shape \[\.\.\., 2\]"):
        _around_a_square().distances(torch.zeros(3, 2), torch.zeros(2, 2))


def _transitions(path, goal, reward=None, terminated=None):
    """The transitions of one episode along ``path`` [T + 1, 2] toward ``goal``."""
    steps = len(path) - 1
    return TensorDict(
        {
            "achieved_goal": path[:-1],
            "goal_state": goal.expand(steps, 2),
            "next": {
                "achieved_goal": path[1:],
                "reward": torch.zeros(steps, 1) if reward is None else reward,
                "terminated": torch.zeros(steps, 1, dtype=torch.bool)
                if terminated is None
                else terminated,
            },
        },
        batch_size=[steps],
    )


DETOUR = torch.tensor([[0.0, 2.0], [0.0, 1.0], [1.0, 0.5], [2.0, 0.5], [3.5, 1.0], [4.0, 2.0]])


def test_shaping_telescopes_so_the_optimal_policy_is_kept():
    planner, goal, gamma, scale = _around_a_square(), torch.tensor([4.0, 2.0]), 0.9, 2.0
    reward = torch.rand(len(DETOUR) - 1, 1, generator=torch.Generator().manual_seed(0))
    shaping = GeodesicReward(planner.distances, "shaping", gamma=gamma, scale=scale)
    shaped = shaping(_transitions(DETOUR, goal, reward.clone()))["next", "reward"]
    discounts = gamma ** torch.arange(len(reward)).float()[:, None]
    potential = -planner.distances(DETOUR, goal.expand_as(DETOUR)) / scale
    # sum_t gamma^t (r_t + gamma Phi_{t+1} - Phi_t) = sum_t gamma^t r_t + gamma^T Phi_T - Phi_0
    extra = gamma ** len(reward) * potential[-1] - potential[0]
    assert torch.allclose((discounts * shaped).sum(), (discounts * reward).sum() + extra)
    # each step along the detour is paid for its progress, though it leads away at first
    assert (shaped - reward > 0).all()


def test_an_ended_episode_has_no_potential_after_its_last_step():
    planner, goal = _around_a_square(), torch.tensor([4.0, 2.0])
    terminated = torch.tensor([[False], [True]])
    batch = _transitions(DETOUR[:3], goal, terminated=terminated)
    shaped = GeodesicReward(planner.distances, "shaping", gamma=0.5, scale=1.0)(batch)
    before = planner.distances(DETOUR[:2], goal.expand(2, 2))
    after = planner.distances(DETOUR[1:3], goal.expand(2, 2))
    expected = torch.stack((-0.5 * after[0] + before[0], before[1]))[:, None]
    assert torch.allclose(shaped["next", "reward"], expected)


def test_the_plain_geodesic_reward_is_minus_the_scaled_distance_after_the_step():
    planner, goal = _around_a_square(), torch.tensor([4.0, 2.0])
    geodesic = GeodesicReward(planner.distances, "reward", gamma=0.98, scale=4.0)
    assert set(geodesic.keys) == {"goal_state", ("next", "achieved_goal")}  # reward: written
    rewarded = geodesic(_transitions(DETOUR, goal, torch.ones(len(DETOUR) - 1, 1)))
    expected = -planner.distances(DETOUR[1:], goal.expand(len(DETOUR) - 1, 2))[:, None] / 4.0
    assert torch.allclose(rewarded["next", "reward"], expected)


def _headed(batch, generator):
    """``batch`` with random robot states at its achieved goals (position and heading)."""
    for prefix in ((), ("next",)):
        where = batch[(*prefix, "achieved_goal")]
        heading = (torch.rand(len(where), 1, generator=generator) * 2 - 1) * torch.pi
        batch[(*prefix, "state")] = torch.cat((where, heading), -1)
    return batch


@pytest.mark.parametrize("mode", ["shaping", "reward"])
def test_a_reward_reading_the_features_distances_equals_one_that_looks_them_up(mode):
    planner, generator = _around_a_square(), torch.Generator().manual_seed(3)
    ends = torch.rand(41, 2, generator=generator) * 4
    reward = torch.rand(40, 1, generator=generator)
    batch = _headed(_transitions(ends, torch.tensor([4.0, 2.0]), reward), generator)
    looked_up = GeodesicReward(planner.distances, mode, gamma=0.9, scale=2.0)(batch.clone())
    features = GeodesicFeatures(
        planner.distances_and_directions, scale=8.0, distance_key="geodesic_distance"
    )
    read = GeodesicReward(
        planner.distances, mode, gamma=0.9, scale=2.0, distance_key="geodesic_distance"
    )
    rewritten = read(features(batch.clone()))
    for prefix, where in (((), ends[:-1]), (("next",), ends[1:])):
        distance = planner.distances(where, batch["goal_state"])[:, None]
        assert torch.equal(rewritten[(*prefix, "geodesic_distance")], distance)
    # to the last bit: a run that shares the look-up has the numbers of one that does not
    assert torch.equal(rewritten["next", "reward"], looked_up["next", "reward"])


def test_the_features_of_the_states_alone_are_those_of_a_whole_transition():
    planner, generator = _around_a_square(), torch.Generator().manual_seed(4)
    ends = torch.rand(33, 2, generator=generator) * 4
    batch = _headed(_transitions(ends, torch.tensor([0.0, 4.0])), generator)
    features = GeodesicFeatures(planner.distances_and_directions, scale=8.0)
    whole = features(batch.clone())
    alone = features.states_only(batch.exclude("next"))
    assert torch.equal(alone["geodesic_features"], whole["geodesic_features"])
    assert alone.get("next", None) is None


@pytest.mark.parametrize(
    ("mode", "gamma", "scale", "match"),
    [
        ("none", 0.9, 1.0, "mode='none'"),
        ("shaping", 0.0, 1.0, "gamma"),
        ("reward", 0.9, 0.0, "scale"),
    ],
)
def test_bad_settings_are_refused(mode, gamma, scale, match):
    with pytest.raises(ValueError, match=match):
        GeodesicReward(_around_a_square().distances, mode, gamma=gamma, scale=scale)
