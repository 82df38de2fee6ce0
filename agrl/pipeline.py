"""The stages of a run, each skipped or reused when its config and inputs are unchanged.

Every stage records ``stages/<name>.json`` in the run directory: its *key* (a SHA-256 of the
config entries it reads and of the keys of the stages whose outputs it reads), whether it
finished, its result and its duration. Then, for each stage of ``agrl run`` (or of a single
``agrl <stage>``):

- a finished record with the current key: the stage is skipped (``resume=true`` after a kill
  redoes nothing that finished; ``learn`` continues from its last checkpoint);
- otherwise, with ``cache=true``, an entry ``cache_dir/<name>/<key>/`` left by any earlier
  run: its outputs are copied in (``agrl run reward=log`` after a first run explores and
  discovers nothing);
- otherwise the stage runs, and its outputs are copied into the cache.

Keys chain: a new exploration changes the key of discovery, which changes the key of learning.
Outputs of another stage found in the run directory without a record (e.g. a goal model put
there by hand) are keyed by their content.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig
from torchrl.record.loggers import Logger

import agrl
from agrl import discover, distill, explore, learn
from agrl.artifacts import copy_atomic, write_json
from agrl.factories import plain
from agrl.loggers import close_logger, make_logger
from agrl.run_dirs import STAGE_DIR

# Entries of the env config that only the learning stage reads.
LEARN_ONLY_ENV_KEYS = (
    "success_threshold",
    "robot_frame_goal",
    "robot_frame_scale",
    "train_start",
    "waypoints",
)


@dataclass(frozen=True)
class Stage:
    """One stage of the pipeline.

    Attributes:
        name: the stage's name (``agrl <name>``).
        run: ``run(cfg, run_dir, logger)`` writes the outputs and returns a result (a
            dataclass); ``logger`` is a TorchRL logger or ``None``.
        config_keys: top-level config entries whose values the stage's outputs depend on.
        inputs: the stages whose outputs it reads.
        outputs: the files and folders it writes into the run directory.
    """

    name: str
    run: Callable[[DictConfig, Path, Logger | None], Any]
    config_keys: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]


STAGES: dict[str, Stage] = {
    stage.name: stage
    for stage in (
        Stage(
            "explore",
            explore.run_explore,
            ("env", "explore", "seed", "device"),
            (),
            (explore.ARCHIVE_DIR, explore.COVERAGE_CSV, explore.FIGURE),
        ),
        Stage(
            "discover",
            discover.run_discover,
            ("env", "goal_space", "seed", "device"),
            ("explore",),
            (
                discover.GOAL_MODEL_FILE,
                discover.METRICS_JSON,
                discover.HISTORY_CSV,
                discover.FIGURE,
            ),
        ),
        Stage(
            "learn",
            learn.run_learn,
            ("env", "learn", "reward", "reward_sigma2", "seed", "device"),
            ("explore", "discover"),
            (
                learn.METRICS_CSV,
                learn.EVAL_JSON,
                learn.CURVE_FIGURE,
                learn.TRAJECTORY_FIGURE,
                learn.WAYPOINT_FIGURE,
                learn.ACTOR_FILE,
            ),
        ),
        Stage(
            "distill",
            distill.run_distill,
            ("env", "learn", "reward", "reward_sigma2", "distill", "seed", "device"),
            ("explore", "discover", "learn"),
            (
                distill.STUDENT_FILE,
                distill.DISTILL_CSV,
                distill.DISTILL_JSON,
                distill.CURVE_FIGURE,
                distill.TRAJECTORY_FIGURE,
            ),
        ),
    )
}


def run_stages(cfg: DictConfig) -> list[str]:
    """The stages ``agrl run`` runs, in order: ``cfg.run_stages``, checked.

    Raises:
        ValueError: naming an entry that is not a stage, or a stage before one it reads from.
    """
    names = list(cfg.run_stages)
    for position, name in enumerate(names):
        if name not in STAGES:
            raise ValueError(
                f"run_stages: unknown stage {name!r}: expected among {', '.join(STAGES)}"
            )
        later = [source for source in STAGES[name].inputs if source in names[position:]]
        if later:
            raise ValueError(f"run_stages: {name!r} reads from {later[0]!r}, which comes after it")
    return names


@dataclass(frozen=True)
class StageOutcome:
    """What happened to one stage of a run.

    Attributes:
        name: the stage.
        status: ``"ran"``, ``"cached"`` (outputs copied from the cache) or ``"done"``
            (finished earlier in this run directory).
        seconds: this time's duration.
        result: the stage's result as a dict (from its record when it did not run).
    """

    name: str
    status: str
    seconds: float
    result: dict[str, Any]


def _hash(payload: Any) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def _content_hash(paths: Sequence[Path]) -> str:
    digest = hashlib.sha256()
    for path in paths:
        files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
        for file in files:
            digest.update(str(file.relative_to(path.parent)).encode())
            digest.update(file.read_bytes())
    return digest.hexdigest()


class Pipeline:
    """Runs stages of ``cfg`` in ``run_dir``, skipping or reusing the unchanged ones.

    Args:
        cfg: the run config (``cache`` and ``cache_dir`` included).
        run_dir: the run directory.
    """

    def __init__(self, cfg: DictConfig, run_dir: Path) -> None:
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.cache_dir = Path(cfg.cache_dir) if cfg.cache else None

    def record_path(self, name: str) -> Path:
        return self.run_dir / STAGE_DIR / f"{name}.json"

    def record(self, name: str) -> dict[str, Any] | None:
        """The stage's record in this run directory (``None`` when there is none)."""
        path = self.record_path(name)
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"{path} is not a valid stage record: {error}") from error

    def key(self, name: str) -> str:
        """The key of stage ``name`` for this config and the inputs in the run directory."""
        stage = STAGES[name]
        config = {}
        for entry in stage.config_keys:
            value = self.cfg[entry]
            value = plain(value) if isinstance(value, DictConfig) else value
            if entry == "env" and name not in ("learn", "distill"):
                value = {k: v for k, v in value.items() if k not in LEARN_ONLY_ENV_KEYS}
            config[entry] = value
        inputs = {}
        for source in stage.inputs:
            record = self.record(source)
            if record is not None and record.get("finished"):
                inputs[source] = record["key"]
            else:
                paths = [self.run_dir / out for out in STAGES[source].outputs]
                inputs[source] = _content_hash([p for p in paths if p.exists()])
        return _hash({"stage": name, "agrl": agrl.__version__, "config": config, "inputs": inputs})

    def run(self, names: Sequence[str]) -> list[StageOutcome]:
        """Runs (or skips, or reuses) the stages ``names`` in order."""
        logger = make_logger(self.cfg, self.run_dir)
        try:
            return [self._run_stage(STAGES[name], logger) for name in names]
        finally:
            close_logger(logger)

    def _run_stage(self, stage: Stage, logger: Logger | None) -> StageOutcome:
        start = time.perf_counter()
        key = self.key(stage.name)
        record = self.record(stage.name)
        if record is not None and record["key"] == key and record.get("finished"):
            return StageOutcome(stage.name, "done", time.perf_counter() - start, record["result"])
        if record is not None and record["key"] != key and self.cfg.resume:
            raise ValueError(
                f"resume=true, but {self.record_path(stage.name)} was started with another "
                f"config or other inputs for stage {stage.name!r}: resume with the same "
                "overrides, or start a new run_dir"
            )
        cached = self._from_cache(stage, key)
        if cached is not None:
            self._write_record(stage.name, key, cached["result"], cached["seconds"])
            return StageOutcome(stage.name, "cached", time.perf_counter() - start, cached["result"])
        self._write_record(stage.name, key, None, None)
        result = stage.run(self.cfg, self.run_dir, logger)
        if dataclasses.is_dataclass(result):
            result = dataclasses.asdict(result)
        seconds = time.perf_counter() - start
        self._write_record(stage.name, key, result, seconds)
        self._to_cache(stage, key)
        return StageOutcome(stage.name, "ran", seconds, result)

    def _write_record(
        self, name: str, key: str, result: dict[str, Any] | None, seconds: float | None
    ) -> None:
        record = {"key": key, "finished": result is not None, "result": result, "seconds": seconds}
        write_json(self.record_path(name), record)

    def _cache_entry(self, stage: Stage, key: str) -> Path | None:
        return None if self.cache_dir is None else self.cache_dir / stage.name / key

    def _from_cache(self, stage: Stage, key: str) -> dict[str, Any] | None:
        entry = self._cache_entry(stage, key)
        if entry is None or not (entry / "record.json").is_file():
            return None
        for output in stage.outputs:
            if (entry / output).exists():
                copy_atomic(entry / output, self.run_dir / output)
        return json.loads((entry / "record.json").read_text())

    def _to_cache(self, stage: Stage, key: str) -> None:
        entry = self._cache_entry(stage, key)
        if entry is None:
            return
        # Outputs first, the record last: an entry without its record is never read.
        for output in stage.outputs:
            if (self.run_dir / output).exists():
                copy_atomic(self.run_dir / output, entry / output)
        copy_atomic(self.record_path(stage.name), entry / "record.json")


def summary_table(outcomes: Sequence[StageOutcome]) -> str:
    """The console's final table: one line per stage with its status, time and result."""
    lines = [f"{'stage':<9} {'status':<7} {'seconds':>8}  result"]
    for outcome in outcomes:
        items = ", ".join(
            f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in outcome.result.items()
            if k != "seconds"
        )
        lines.append(f"{outcome.name:<9} {outcome.status:<7} {outcome.seconds:>8.1f}  {items}")
    return "\n".join(lines)
