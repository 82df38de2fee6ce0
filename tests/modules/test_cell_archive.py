import hashlib
import json
import re
from pathlib import Path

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
from agrl.modules._checksum import sha256_file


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
    with pytest.raises(ValueError, match="archive2/achieved_goal.memmap: missing, expected 16"):
        CellArchive.load(path)


def _snapshot(directory: Path) -> dict[str, tuple[bytes, int]]:
    """Bytes and modification time of every file under ``directory``."""
    return {
        file.relative_to(directory).as_posix(): (file.read_bytes(), file.stat().st_mtime_ns)
        for file in sorted(directory.rglob("*"))
        if file.is_file()
    }


def _saved(tmp_path: Path) -> tuple[CellArchive, Path]:
    archive = _archive([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    return archive, archive.save(tmp_path / "archive")


def test_sha256_file_streams_in_chunks(tmp_path):
    file = tmp_path / "blob"
    file.write_bytes(bytes(range(256)) * 41)
    expected = hashlib.sha256(file.read_bytes()).hexdigest()
    assert sha256_file(file) == sha256_file(file, chunk_size=7) == expected
    with pytest.raises(FileNotFoundError):
        sha256_file(tmp_path / "nope")


def test_save_records_size_checksum_shape_and_dtype_of_every_file(tmp_path):
    _, path = _saved(tmp_path)
    files = json.loads((path / "agrl_archive.json").read_text())["files"]
    on_disk = {p.relative_to(path).as_posix() for p in path.rglob("*") if p.is_file()}
    assert set(files) == on_disk - {"agrl_archive.json"}
    assert files["achieved_goal.memmap"] == {
        "shape": [3, 2],
        "dtype": "float32",
        "bytes": 24,
        "sha256": hashlib.sha256((path / "achieved_goal.memmap").read_bytes()).hexdigest(),
    }
    assert files["visits.memmap"]["dtype"] == "int64"
    assert files["state/state.memmap"]["shape"] == [3, 3]
    assert "shape" not in files["meta.json"]  # tensordict's own metadata: size and checksum


def test_good_archive_loads_and_is_left_untouched(tmp_path):
    archive, path = _saved(tmp_path)
    before = _snapshot(path)
    loaded = CellArchive.load(path)
    assert (loaded.data == archive.data).all()
    loaded.data["visits"] += 1  # the loaded cells are in memory, not views of the files
    assert _snapshot(path) == before


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("achieved_goal.memmap", "expected 24 (shape [3, 2] float32)"),
        ("state/state.memmap", "expected 36 (shape [3, 3] float32)"),
        ("found_at.memmap", "expected 24 (shape [3] int64)"),
    ],
)
def test_truncated_memmap_file_is_refused_and_not_written(tmp_path, name, expected):
    _, path = _saved(tmp_path)
    file = path / name
    file.write_bytes(file.read_bytes()[:10])
    before = _snapshot(path)
    message = f"{file}: 10 bytes, {expected}: the file is truncated or changed; re-run agrl explore"
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        CellArchive.load(path)
    assert _snapshot(path) == before  # not grown back, not touched


@pytest.mark.parametrize("name", ["achieved_goal.memmap", "visits.memmap", "meta.json"])
def test_one_changed_byte_is_a_checksum_error(tmp_path, name):
    _, path = _saved(tmp_path)
    file = path / name
    data = bytearray(file.read_bytes())
    data[len(data) // 2] ^= 0x01
    file.write_bytes(bytes(data))
    before = _snapshot(path)
    with pytest.raises(ValueError, match=f"^{re.escape(str(file))}: SHA-256 differs") as info:
        CellArchive.load(path)
    assert "\n" not in str(info.value) and "corrupted or changed" in str(info.value)
    assert _snapshot(path) == before


def test_missing_memmap_file_is_named(tmp_path):
    _, path = _saved(tmp_path)
    (path / "state" / "state.memmap").unlink()
    message = f"{path}/state/state.memmap: missing, expected 36 bytes (shape [3, 3] float32)"
    with pytest.raises(ValueError, match=re.escape(message)):
        CellArchive.load(path)


def test_bad_file_records_are_refused(tmp_path):
    _, path = _saved(tmp_path)
    meta_file = path / "agrl_archive.json"
    meta = json.loads(meta_file.read_text())
    good = dict(meta["files"])
    meta["files"] = {**good, "../outside": good["meta.json"]}
    meta_file.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="bad file record '../outside'"):
        CellArchive.load(path)
    meta["files"] = {
        **good,
        "achieved_goal.memmap": {**good["achieved_goal.memmap"], "shape": [2, 3]},
    }
    meta_file.write_text(json.dumps(meta))
    message = "read as shape [3, 2] float32, recorded as shape [2, 3] float32"
    with pytest.raises(ValueError, match=re.escape(message)):
        CellArchive.load(path)


def _strip_records(path: Path) -> None:
    """Turns a saved archive into one saved without file records (the earlier format)."""
    meta_file = path / "agrl_archive.json"
    meta = json.loads(meta_file.read_text())
    del meta["files"]
    meta_file.write_text(json.dumps(meta))


def test_archive_without_records_loads_with_a_warning(tmp_path):
    archive, path = _saved(tmp_path)
    _strip_records(path)
    before = _snapshot(path)
    with pytest.warns(UserWarning, match="saved without checksums"):
        loaded = CellArchive.load(path)
    assert (loaded.data == archive.data).all()
    assert _snapshot(path) == before


def test_archive_without_records_is_still_size_checked(tmp_path):
    _, path = _saved(tmp_path)
    _strip_records(path)
    file = path / "achieved_goal.memmap"
    file.write_bytes(file.read_bytes()[:12])
    before = _snapshot(path)
    message = f"{file}: 12 bytes, expected 24 (shape [3, 2] float32)"
    with pytest.warns(UserWarning), pytest.raises(ValueError, match=re.escape(message)):
        CellArchive.load(path)
    assert _snapshot(path) == before
