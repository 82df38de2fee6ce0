import json

import pytest
import torch
from tensordict import TensorDict

from agrl.modules import (
    CellArchive,
    CountBasedSelector,
    DistanceCellRule,
    FrontierSelector,
    StartOnlySelector,
    UniformSelector,
)


def _archive(points: list[list[float]]) -> CellArchive:
    archive = CellArchive(DistanceCellRule(5.0), capacity=2)
    goals = torch.tensor(points)
    states = TensorDict({"state": torch.cat((goals, torch.zeros(len(goals), 1)), -1)}, [len(goals)])
    archive.add(states, goals, found_at=torch.arange(len(goals)))
    return archive


def test_add_dedups_counts_visits_and_grows():
    archive = _archive([[0.0, 0.0], [10.0, 0.0], [1.0, 0.0], [20.0, 0.0], [30.0, 0.0]])
    assert len(archive) == 4  # [1, 0] is within 5 of [0, 0]
    assert archive.goals.tolist() == [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]]
    assert archive.data["found_at"].tolist() == [0, 1, 3, 4]
    more = torch.tensor([[0.5, 0.5], [9.0, 0.0], [40.0, 0.0]])
    added = archive.add(TensorDict({"state": torch.zeros(3, 3)}, [3]), more, found_at=7)
    assert added == 1 and len(archive) == 5
    assert archive.data["visits"].tolist() == [2, 2, 1, 1, 1]
    assert archive.env_states["state"].shape == (5, 3)


def test_add_rejects_bad_input():
    archive = CellArchive(DistanceCellRule(5.0))
    with pytest.raises(ValueError, match="NaN"):
        archive.add(TensorDict({"s": torch.zeros(1, 1)}, [1]), torch.tensor([[float("nan"), 0]]), 0)
    with pytest.raises(ValueError, match="must be"):
        archive.add(TensorDict({"s": torch.zeros(2, 1)}, [2]), torch.zeros(3, 2), 0)
    with pytest.raises(ValueError, match="empty"):
        _ = archive.goals


def test_selection_weights():
    archive = _archive([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    archive.mark_chosen(torch.tensor([0, 0, 0, 1]))
    expected = torch.tensor([0.5, 2**-0.5, 1.0])
    assert torch.allclose(CountBasedSelector().weights(archive), expected)
    archive.data["visits"][:] = torch.tensor([3, 0, 1])
    frontier = FrontierSelector().weights(archive)
    assert torch.allclose(frontier, expected * torch.tensor([0.5, 1.0, 2**-0.5]))
    assert torch.equal(UniformSelector().weights(archive), torch.ones(3))
    assert StartOnlySelector().select(archive, 5).tolist() == [0] * 5
    draws = CountBasedSelector().select(archive, 20_000, torch.Generator().manual_seed(0))
    share = torch.bincount(draws, minlength=3).float() / 20_000
    assert torch.allclose(share, expected / expected.sum(), atol=0.02)
    again = CountBasedSelector().select(archive, 20_000, torch.Generator().manual_seed(0))
    assert torch.equal(draws, again)


def test_save_load_round_trip(tmp_path):
    archive = _archive([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    archive.mark_chosen(torch.tensor([2]))
    archive.save(tmp_path / "archive")
    archive.save(tmp_path / "archive")  # overwriting is atomic and leaves no temp dirs
    assert sorted(p.name for p in tmp_path.iterdir()) == ["archive"]
    loaded = CellArchive.load(tmp_path / "archive")
    assert (loaded.data == archive.data).all()
    assert loaded.cell_rule.spec() == archive.cell_rule.spec()
    assert TensorDict.load_memmap(tmp_path / "archive")["achieved_goal"].shape == (3, 2)
    loaded.add(TensorDict({"state": torch.zeros(1, 3)}, [1]), torch.tensor([[50.0, 0.0]]), 9)
    assert len(loaded) == 4


def test_corrupt_or_foreign_directories_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="not an agrl archive"):
        CellArchive.load(tmp_path)
    archive = _archive([[0.0, 0.0], [10.0, 0.0]])
    path = archive.save(tmp_path / "archive")
    meta = path / "agrl_archive.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "format": "other"}))
    with pytest.raises(ValueError, match="expected 'agrl.CellArchive'"):
        CellArchive.load(path)
    meta.write_text("{not json")
    with pytest.raises(ValueError, match="corrupt"):
        CellArchive.load(path)
    path = archive.save(tmp_path / "archive2")
    (path / "achieved_goal.memmap").unlink()
    with pytest.raises(ValueError, match="archive2"):
        CellArchive.load(path)
