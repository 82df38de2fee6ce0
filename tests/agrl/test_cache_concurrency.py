"""The stage cache shared by concurrent jobs, with real processes: jobs publishing one key at
once leave one job's complete entry, a reader never copies a partial one, and a job killed
while publishing leaves nothing a later job reuses.

The jobs are spawned processes running the pipeline's own cache code on a toy stage whose
outputs are a few files and a folder, each starting with a line naming the job that wrote it,
so that a mix of two jobs' files is visible.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import signal
import time
import warnings
from pathlib import Path
from typing import Any

import pytest
from omegaconf import OmegaConf

from agrl.artifacts import copy_atomic, file_hashes
from agrl.pipeline import STAGES, Pipeline, Stage

FILES = ("a.bin", "b.bin", "c.bin", "folder/x.bin", "folder/y.bin")
OUTPUTS = ("a.bin", "b.bin", "c.bin", "folder")
# Large enough that copying a file takes a moment, so two jobs' copies overlap.
FILE_SIZE = 1 << 16
ROUNDS = 30
SPAWN = multiprocessing.get_context("spawn")
# The barrier that makes the two writers of a pool start each publication together.
_barrier: Any = None


def _write_outputs(run_dir: Path, tag: str) -> None:
    """The toy stage's outputs, every file starting with the line ``tag``."""
    payload = tag.encode() * (FILE_SIZE // len(tag))
    for name in FILES:
        path = run_dir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(tag.encode() + b"\n" + payload)


def _toy_run(cfg, run_dir: Path, logger) -> dict[str, str]:
    tag = f"pid {os.getpid()} at {time.time_ns()}"
    _write_outputs(run_dir, tag)
    return {"tag": tag}


TOY = Stage("toy", _toy_run, ("seed",), (), OUTPUTS)


def _tags(root: Path) -> set[str]:
    """The first lines of the toy outputs under ``root`` (one tag: one job's files)."""
    return {(root / name).read_bytes().split(b"\n", 1)[0].decode() for name in FILES}


def _complete_entry_problem(entry: Path) -> str | None:
    """What makes ``entry`` other than one job's complete entry (``None``: nothing)."""
    record = json.loads((entry / "record.json").read_text())
    found = {}
    for output in OUTPUTS:
        found.update(file_hashes(entry / output, entry))
    if found != record["outputs"] or sorted(found) != sorted(FILES):
        return f"{entry}: its files do not match its record"
    if _tags(entry) != {record["result"]["tag"]}:
        return f"{entry}: files of {sorted(_tags(entry))} under the record of one job"
    return None


def _init_worker(barrier: Any) -> None:
    global _barrier
    _barrier = barrier


def _wait(_: int) -> None:
    _barrier.wait(timeout=120)


def _publish_rounds(cfg: dict, run_dir: str, job: int, keys: list[str]) -> None:
    """Publishes the toy stage under each of ``keys`` in turn, each time with other outputs,
    starting each publication together with the other writer."""
    pipeline = Pipeline(OmegaConf.create(cfg), Path(run_dir))
    for number, key in enumerate(keys):
        tag = f"job {job} round {number}"
        _write_outputs(pipeline.run_dir, tag)
        pipeline._write_record(TOY, key, {"tag": tag}, 0.0)
        _barrier.wait(timeout=60)
        pipeline._to_cache(TOY, key)


def _publish_over_damage(cfg: dict, run_dir: str, job: int, key: str, rounds: int) -> None:
    """Publishes the toy stage under ``key`` ``rounds`` times together with the other writer;
    before each round job 0 damages the entry (one file's bytes changed, as a bad disk or a
    hand edit would), so that both writers race to replace it."""
    pipeline = Pipeline(OmegaConf.create(cfg), Path(run_dir))
    entry = pipeline._cache_entry(TOY, key)
    for number in range(rounds):
        tag = f"job {job} round {number}"
        _write_outputs(pipeline.run_dir, tag)
        pipeline._write_record(TOY, key, {"tag": tag}, 0.0)
        if job == 0 and (entry / "a.bin").is_file():
            time.sleep(0.02)  # the complete entry stays a moment for the reader to find
            damaged = entry / ".damaged"
            damaged.write_bytes(b"damaged")
            os.replace(damaged, entry / "a.bin")
        _barrier.wait(timeout=60)
        pipeline._to_cache(TOY, key)
        _barrier.wait(timeout=60)


def _publish_and_hang(cfg: dict, run_dir: str, marker: str) -> None:
    """Runs the toy stage through ``Pipeline.run`` and stops for good inside its publication,
    after copying two of its outputs, once ``marker`` says so."""
    from agrl import stage_cache

    STAGES["toy"] = TOY
    original = stage_cache.copy_atomic
    copies = []

    def copy_then_hang(source, path):
        result = original(source, path)
        copies.append(path)
        if Path(path).is_relative_to(cfg["cache_dir"]) and len(copies) == 2:
            Path(marker).write_text(str(os.getpid()))
            time.sleep(600)
        return result

    stage_cache.copy_atomic = copy_then_hang
    Pipeline(OmegaConf.create(cfg), Path(run_dir)).run(["toy"])


@pytest.fixture(scope="module")
def writers():
    """Two spawned processes whose tasks can wait on a shared barrier."""
    pool = SPAWN.Pool(2, initializer=_init_worker, initargs=(SPAWN.Barrier(2),))
    pool.map(_wait, range(2), chunksize=1)  # both started (each imports agrl: seconds)
    yield pool
    pool.terminate()
    pool.join()


@pytest.fixture
def toy_config(tmp_path, compose_config, tiny, monkeypatch):
    """The resolved config of a run with a stage cache of its own, and the toy stage."""
    monkeypatch.setitem(STAGES, "toy", TOY)
    cfg = compose_config(
        *tiny, "logger=none", f"cache_dir={tmp_path / 'cache'}", f"run_dir={tmp_path}"
    )
    return OmegaConf.to_container(cfg, resolve=True)


def _keys(count: int) -> list[str]:
    return [hashlib.sha256(f"round {number}".encode()).hexdigest() for number in range(count)]


def test_jobs_publishing_one_key_at_once_leave_one_complete_entry(tmp_path, toy_config, writers):
    keys = _keys(ROUNDS)
    jobs = [
        writers.apply_async(_publish_rounds, (toy_config, str(tmp_path / f"job{job}"), job, keys))
        for job in range(2)
    ]
    for job in jobs:
        job.get(timeout=120)
    stage_dir = tmp_path / "cache" / "toy"
    assert sorted(path.name for path in stage_dir.iterdir()) == sorted(keys)  # no temporaries
    problems = [_complete_entry_problem(stage_dir / key) for key in keys]
    assert [problem for problem in problems if problem] == []
    for number, key in enumerate(keys):
        assert _tags(stage_dir / key) <= {f"job {job} round {number}" for job in range(2)}


def test_a_reader_never_copies_a_partial_entry(tmp_path, toy_config, writers):
    key = _keys(1)[0]
    jobs = [
        writers.apply_async(
            _publish_over_damage, (toy_config, str(tmp_path / f"job{job}"), job, key, ROUNDS)
        )
        for job in range(2)
    ]
    reader = Pipeline(OmegaConf.create(toy_config), tmp_path / "reader")
    hits = misses = 0
    while not all(job.ready() for job in jobs):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a damaged entry is ignored with a warning
            record = reader._from_cache(TOY, key)
        if record is None:
            misses += 1
            continue
        hits += 1
        found = {}
        for output in OUTPUTS:
            found.update(file_hashes(reader.run_dir / output, reader.run_dir))
        assert found == record["outputs"]
        assert _tags(reader.run_dir) == {record["result"]["tag"]}
    for job in jobs:
        job.get(timeout=1)
    assert hits > 0 and misses > 0  # it read both while complete and while damaged or absent
    stage_dir = tmp_path / "cache" / "toy"
    assert [path.name for path in stage_dir.iterdir()] == [key]
    assert _complete_entry_problem(stage_dir / key) is None


def test_a_job_killed_while_publishing_leaves_nothing_reused(tmp_path, toy_config):
    marker = tmp_path / "hanging"
    job = SPAWN.Process(target=_publish_and_hang, args=(toy_config, str(tmp_path), str(marker)))
    job.start()
    try:
        deadline = time.monotonic() + 60
        while not marker.exists() and job.is_alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert marker.exists(), "the job did not reach its publication"
    finally:
        os.kill(job.pid, signal.SIGKILL)
        job.join(timeout=30)
    assert job.exitcode == -signal.SIGKILL
    stage_dir = tmp_path / "cache" / "toy"
    left = set(stage_dir.iterdir())
    assert left and all(path.name.startswith(".") for path in left)  # a name never read
    later = Pipeline(OmegaConf.create(toy_config), tmp_path / "later")
    (outcome,) = later.run(["toy"])
    assert outcome.status == "ran"
    entry = stage_dir / later.key("toy")
    assert _complete_entry_problem(entry) is None
    assert _tags(entry) == {outcome.result["tag"]}
    assert set(stage_dir.iterdir()) == {entry, *left}  # so young, it may be a live job's
    # A day later the next publication clears it, and keeps the complete entry there.
    for path in left:
        os.utime(path, (time.time() - 2 * 86400,) * 2)
    Pipeline(OmegaConf.create(toy_config), tmp_path / "other")._to_cache(TOY, entry.name)
    assert list(stage_dir.iterdir()) == [entry]
    assert _tags(entry) == {outcome.result["tag"]}
    (again,) = Pipeline(OmegaConf.create(toy_config), tmp_path / "third").run(["toy"])
    assert again.status == "cached" and again.result == outcome.result


def test_an_entry_written_file_by_file_is_still_read(tmp_path, toy_config):
    """Entries already on disk were written output by output, then the record, with copy
    leftovers of killed jobs possibly inside: the same layout, read as before."""
    first = Pipeline(OmegaConf.create({**toy_config, "cache": False}), tmp_path / "first")
    (outcome,) = first.run(["toy"])
    entry = tmp_path / "cache" / "toy" / first.key("toy")
    for output in OUTPUTS:
        copy_atomic(first.run_dir / output, entry / output)
    copy_atomic(first.record_path("toy"), entry / "record.json")
    (entry / ".a.bin.x1y2z3").mkdir()  # a copy that a killed job left
    (cached,) = Pipeline(OmegaConf.create(toy_config), tmp_path / "second").run(["toy"])
    assert cached.status == "cached" and cached.result == outcome.result
    assert _tags(tmp_path / "second") == {outcome.result["tag"]}
