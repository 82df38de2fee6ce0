import pytest
import torch

from agrl.envs import DiffDriveEnv
from agrl.modules import (
    CellArchive,
    CountBasedSelector,
    DistanceCellRule,
    FrontierSelector,
    GoExploreCollector,
    StartOnlySelector,
    UniformStateSampler,
    measure_coverage,
)


def _collector(env, frames, selector=None, seed=0, **kwargs):
    return GoExploreCollector(
        env,
        CellArchive(DistanceCellRule(5.0)),
        selector or FrontierSelector(),
        explore_steps=kwargs.pop("explore_steps", 100),
        total_frames=frames,
        repeat_action_prob=0.98,
        seed=seed,
        **kwargs,
    )


def test_yields_transitions_and_respects_the_budget():
    env = DiffDriveEnv(num_envs=16)
    collector = _collector(env, frames=16 * 30 * 3 + 100, explore_steps=30)
    batches = list(collector)
    assert [b.shape for b in batches] == [torch.Size([16, 30])] * 3 + [torch.Size([16, 6])]
    assert collector.frames == 16 * 30 * 3 + 16 * 6 <= 16 * 30 * 3 + 100
    assert {"action", "observation", ("next", "achieved_goal")} <= set(batches[0].keys(True))
    collector.shutdown()


def test_only_states_the_env_really_reached_are_archived():
    env = DiffDriveEnv(num_envs=32)
    collector = _collector(env, frames=32 * 100 * 5)
    reached = [env.reset()["state"][:1]]
    for batch in collector:
        reached.append(batch["next", "state"].reshape(-1, 3))
    reached = torch.cat(reached)
    archived = collector.archive.env_states["state"]
    assert (archived[:, None] == reached[None]).all(-1).any(-1).all()
    assert torch.equal(collector.archive.goals, archived[:, :2])
    assert env.is_valid_goal(collector.archive.goals).all()


def test_go_explore_covers_dots_within_200k_steps_and_beats_the_random_walk():
    env = DiffDriveEnv(num_envs=64, map="dots")
    go_explore = _collector(env, frames=200_000)
    for _ in go_explore:
        pass
    walk = _collector(env, frames=200_000, selector=StartOnlySelector())
    for _ in walk:
        pass
    ours = measure_coverage(env, go_explore.archive.goals)
    baseline = measure_coverage(env, walk.archive.goals)
    assert ours.coverage >= 0.90
    assert baseline.coverage < ours.coverage - 0.3


def test_resume_from_state_dict_reproduces_the_uninterrupted_run():
    frames = 32 * 50 * 4

    def fresh():
        return _collector(DiffDriveEnv(num_envs=32), frames=frames, explore_steps=50, seed=7)

    uninterrupted = fresh()
    for _ in uninterrupted:
        pass
    first = fresh()
    for i, _ in enumerate(first):
        if i == 1:
            break
    state = first.state_dict()
    resumed = fresh()
    resumed.load_state_dict(state)
    for _ in resumed:
        pass
    assert resumed.frames == uninterrupted.frames
    assert (resumed.archive.data == uninterrupted.archive.data).all()


def test_bad_settings_are_clear_errors():
    env = DiffDriveEnv(num_envs=4, max_steps=50)
    with pytest.raises(ValueError, match="max_steps"):
        _collector(env, frames=100, explore_steps=100)
    with pytest.raises(ValueError, match="repeat_action_prob"):
        GoExploreCollector(
            env,
            CellArchive(DistanceCellRule(5.0)),
            CountBasedSelector(),
            explore_steps=10,
            repeat_action_prob=1.0,
        )


def test_uniform_baseline_puts_many_states_inside_obstacles():
    env = DiffDriveEnv()
    archive = UniformStateSampler(env, DistanceCellRule(5.0)).sample(
        3717, torch.Generator().manual_seed(0)
    )
    assert len(archive) == 3717
    result = measure_coverage(env, archive.goals)
    assert result.valid_fraction < 0.6  # about 46% of the map is reachable free space
    assert result.points == 3717
