"""The stages of a run, each skipped or reused when its config and inputs are unchanged.

Every stage records ``stages/<name>.json`` in the run directory: its *key*, whether it
finished, its result, its duration, the SHA-256 of each output it wrote and the env it ran
on. The key is a SHA-256 of everything the outputs depend on:

- the config entries the stage reads, with a map given as an image file replaced by the
  hash of its content (a map edited at the same path is a new map);
- the content of the files it reads from earlier stages (the archive, the goal model, the
  actor), hashed, not their paths;
- the code: the stage's module and every agrl module it imports, data files included
  (:mod:`agrl.fingerprint`);
- the versions of torch, torchrl, tensordict, mujoco, dm-control, numpy and scipy.

Then, for each stage of ``agrl run`` (or of a single ``agrl <stage>``):

- a finished record with the current key whose outputs are all there, unchanged: the stage
  is skipped (``resume=true`` after a kill redoes nothing that finished; ``learn`` continues
  from its last checkpoint). A record whose outputs are missing or changed is stale: the
  stage runs again (with ``resume=true``, which promises to continue the run as it is, that
  is an error naming the file);
- otherwise, with ``cache=true``, an entry ``cache_dir/<name>/<key>/`` left by any earlier
  run: its outputs are copied in and checked against the entry's hashes (``agrl run
  reward=log`` after a first run explores and discovers nothing);
- otherwise the stage runs, and its outputs and record are published into the cache whole:
  built in a temporary folder beside the entry and renamed into place, so that jobs sharing
  a ``cache_dir`` (many at once, on NFS, some killed midway) only ever read complete
  entries, and two jobs publishing one key leave one job's entry.

A run directory is bound to the env it was explored on (the robot and its map): a stage
with another env is refused before it starts.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig
from torchrl.record.loggers import Logger

from agrl import discover, distill, explore, learn
from agrl.artifacts import file_hashes, write_json
from agrl.envs.maps import BUILTIN_MAPS
from agrl.factories import plain
from agrl.fingerprint import code_fingerprint, library_versions
from agrl.loggers import close_logger, make_logger
from agrl.modules._checksum import sha256_file
from agrl.run_dirs import STAGE_DIR
from agrl.stage_cache import first_mismatch, outputs_hashes, publish_entry, read_entry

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
        reads: the outputs of ``inputs`` it reads (each must exist when it starts).
    """

    name: str
    run: Callable[[DictConfig, Path, Logger | None], Any]
    config_keys: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    reads: tuple[str, ...] = ()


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
            (explore.ARCHIVE_DIR,),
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
            (explore.ARCHIVE_DIR, discover.GOAL_MODEL_FILE),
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
            (explore.ARCHIVE_DIR, discover.GOAL_MODEL_FILE, learn.ACTOR_FILE),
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


def env_identity(env_cfg: DictConfig) -> dict[str, Any]:
    """What binds a run directory to its env: the robot and its map (an image file by the
    hash of its content)."""
    return {"name": env_cfg.name, "map": _map_value(env_cfg.get("map"))}


def _map_value(spec: Any) -> Any:
    """A map setting as the key sees it: a built-in name as it is, an image file by its
    content's hash (the env itself refuses a missing file with a clear error)."""
    if spec is None or spec in BUILTIN_MAPS or not Path(str(spec)).is_file():
        return spec
    return {"image_sha256": sha256_file(spec)}


RECORD_FIELDS = {"key": str, "finished": bool}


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
        """The stage's record in this run directory (``None`` when there is none).

        Raises:
            ValueError: the file is not a stage record (not JSON, or not an object with a
                string ``key`` and a boolean ``finished``).
        """
        path = self.record_path(name)
        if not path.is_file():
            return None
        try:
            record = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ValueError(f"{path} is not a valid stage record: {error}") from error
        if not isinstance(record, dict) or any(
            not isinstance(record.get(field), kind) for field, kind in RECORD_FIELDS.items()
        ):
            raise ValueError(
                f"{path} is not a stage record (a JSON object with a string 'key' and a "
                "boolean 'finished'): delete it to run the stage again"
            )
        return record

    def key(self, name: str) -> str:
        """The key of stage ``name`` for this config, code and the inputs in the run directory.

        Raises:
            ValueError: a file the stage reads is missing from the run directory.
        """
        stage = STAGES[name]
        config = {}
        for entry in stage.config_keys:
            value = self.cfg[entry]
            value = plain(value) if isinstance(value, DictConfig) else value
            if entry == "env":
                if name not in ("learn", "distill"):
                    value = {k: v for k, v in value.items() if k not in LEARN_ONLY_ENV_KEYS}
                if "map" in value:
                    value["map"] = _map_value(value["map"])
            config[entry] = value
        inputs = {}
        for read in stage.reads:
            source = next(s for s in stage.inputs if read in STAGES[s].outputs)
            path = self.run_dir / read
            if not path.exists():
                raise ValueError(
                    f"stage {name!r} reads {path}, which does not exist: run 'agrl {source}' "
                    "(or 'agrl run') in this run_dir first"
                )
            hashes = file_hashes(path, self.run_dir)
            record = self.record(source)
            if record is not None and record["finished"]:
                written = {
                    file: digest
                    for file, digest in record.get("outputs", {}).items()
                    if file == read or file.startswith(f"{read}/")
                }
                if written and written != hashes:
                    stale = (
                        first_mismatch(self.run_dir, written)
                        or f"{path} holds files it did not write"
                    )
                    raise ValueError(
                        f"stage {name!r} reads what stage {source!r} wrote, but {stale}: run "
                        f"'agrl {source}' (or 'agrl run') again"
                    )
            inputs.update(hashes)
        return _hash(
            {
                "stage": name,
                "code": code_fingerprint(stage.run.__module__),
                "libraries": library_versions(),
                "config": config,
                "inputs": inputs,
            }
        )

    def check_env(self) -> None:
        """Refuses to run in a run directory whose stages ran on another env.

        Raises:
            ValueError: naming the run directory's env and this config's.
        """
        current = env_identity(self.cfg.env)
        for name in STAGES:
            record = self.record(name)
            bound = record.get("env") if record is not None else None
            if bound is not None and bound != current:
                raise ValueError(
                    f"{self.run_dir} holds stages run on env {_describe(bound)}, but this run "
                    f"has env {_describe(current)}: use the same env, or a new run_dir"
                )

    def run(self, names: Sequence[str]) -> list[StageOutcome]:
        """Runs (or skips, or reuses) the stages ``names`` in order."""
        self.check_env()
        logger = make_logger(self.cfg, self.run_dir)
        try:
            return [self._run_stage(STAGES[name], logger) for name in names]
        finally:
            close_logger(logger)

    def _run_stage(self, stage: Stage, logger: Logger | None) -> StageOutcome:
        start = time.perf_counter()
        key = self.key(stage.name)
        record = self.record(stage.name)
        if record is not None and record["key"] == key and record["finished"]:
            stale = first_mismatch(self.run_dir, record.get("outputs", {}))
            if stale is None:
                return StageOutcome(
                    stage.name, "done", time.perf_counter() - start, record["result"]
                )
            if self.cfg.resume:
                raise ValueError(
                    f"resume=true, but stage {stage.name!r} cannot be resumed as it was: "
                    f"{stale}; run without resume=true to compute it again"
                )
            warnings.warn(f"stage {stage.name!r} runs again: {stale}", stacklevel=2)
        elif record is not None and record["key"] != key and self.cfg.resume:
            raise ValueError(
                f"resume=true, but {self.record_path(stage.name)} was started with another "
                f"config, code or inputs for stage {stage.name!r}: resume with the same "
                "overrides and code, or start a new run_dir"
            )
        cached = self._from_cache(stage, key)
        if cached is not None:
            self._write_record(stage, key, cached["result"], cached["seconds"])
            return StageOutcome(stage.name, "cached", time.perf_counter() - start, cached["result"])
        self._write_record(stage, key, None, None)
        result = stage.run(self.cfg, self.run_dir, logger)
        if dataclasses.is_dataclass(result):
            result = dataclasses.asdict(result)
        seconds = time.perf_counter() - start
        self._write_record(stage, key, result, seconds)
        self._to_cache(stage, key)
        return StageOutcome(stage.name, "ran", seconds, result)

    def _write_record(
        self, stage: Stage, key: str, result: dict[str, Any] | None, seconds: float | None
    ) -> None:
        finished = result is not None
        record = {
            "key": key,
            "finished": finished,
            "result": result,
            "seconds": seconds,
            "env": env_identity(self.cfg.env),
            "outputs": outputs_hashes(self.run_dir, stage.outputs) if finished else {},
        }
        write_json(self.record_path(stage.name), record)

    def _cache_entry(self, stage: Stage, key: str) -> Path | None:
        return None if self.cache_dir is None else self.cache_dir / stage.name / key

    def _from_cache(self, stage: Stage, key: str) -> dict[str, Any] | None:
        """The cached entry's record, its outputs copied in and verified (``None``: no usable
        entry, the stage then runs; see :func:`agrl.stage_cache.read_entry`)."""
        entry = self._cache_entry(stage, key)
        return None if entry is None else read_entry(entry, stage.outputs, self.run_dir)

    def _to_cache(self, stage: Stage, key: str) -> None:
        """Publishes the stage's outputs and record as the cache entry of ``key``, whole
        (:func:`agrl.stage_cache.publish_entry`)."""
        entry = self._cache_entry(stage, key)
        if entry is not None:
            publish_entry(entry, stage.outputs, self.run_dir, self.record_path(stage.name))


def _describe(identity: dict[str, Any]) -> str:
    map_value = identity.get("map")
    if isinstance(map_value, dict):
        map_value = f"an image file (sha256 {map_value['image_sha256'][:12]})"
    return f"{identity['name']}" + (f" on map {map_value}" if map_value is not None else "")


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
