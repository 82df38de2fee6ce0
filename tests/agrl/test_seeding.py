import pytest
import torch

from agrl.envs import DiffDriveEnv
from agrl.modules import CellArchive, DistanceCellRule, GoExploreCollector, StartOnlySelector
from agrl.seeding import STREAMS, spawn_seeds, stream_generator, stream_seed


def _all_streams(seeds):
    return {
        (seed, stage, consumer): stream_seed(seed, stage, consumer)
        for seed in seeds
        for stage, consumers in STREAMS.items()
        for consumer in consumers
    }


def test_no_stream_of_one_seed_equals_any_stream_of_another():
    streams = _all_streams(range(20))
    assert len(set(streams.values())) == len(streams)
    # ... nor do the first draws of their generators (seed 1's first stream used to be seed 0's
    # second under seed + stream).
    draws = {
        name: int(torch.randint(0, 2**62, (1,), generator=torch.Generator().manual_seed(value)))
        for name, value in streams.items()
    }
    assert len(set(draws.values())) == len(draws)


def test_the_same_seed_gives_the_same_streams():
    assert _all_streams([3]) == _all_streams([3])
    first = torch.rand(5, generator=stream_generator(3, "learn", "env"))
    assert torch.equal(first, torch.rand(5, generator=stream_generator(3, "learn", "env")))


def test_spawned_seeds_are_distinct_and_repeatable():
    seeds = spawn_seeds(7, 4)
    assert len(set(seeds)) == 4 and seeds == spawn_seeds(7, 4)
    assert not set(seeds) & set(spawn_seeds(8, 4))


@pytest.mark.parametrize(
    ("seed", "stage", "consumer"),
    [(0, "learn", "critic"), (0, "evaluate", "env"), (-1, "learn", "env")],
)
def test_unknown_streams_and_negative_seeds_are_refused(seed, stage, consumer):
    with pytest.raises(ValueError):
        stream_seed(seed, stage, consumer)


def _seeded_collector(seed: int) -> GoExploreCollector:
    archive, selector = CellArchive(DistanceCellRule(5.0)), StartOnlySelector()
    env = DiffDriveEnv(num_envs=4)
    return GoExploreCollector(env, archive, selector, explore_steps=5, total_frames=20, seed=seed)


def test_go_explore_seeds_its_generator_and_the_env_independently():
    collector = _seeded_collector(0)
    collector_draw = torch.rand(8, generator=collector.generator)
    env_draw = torch.rand(8, generator=collector.env._generator)
    assert not torch.equal(collector_draw, env_draw)
    again = _seeded_collector(0).env
    assert torch.equal(env_draw, torch.rand(8, generator=again._generator))
