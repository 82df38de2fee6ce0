"""The ``agrl`` command: ``agrl <stage> [hydra overrides]``.

Stages: ``explore``, ``discover``, ``learn``, ``distill`` (after ``learn``: the waypoint agent
taught to a policy given only the target), ``run`` (the stages of ``run_stages`` in order: the
first three, and ``distill`` with ``experiment=direct_distill`` or ``dots_distill``). Each
takes Hydra overrides of ``agrl/conf`` (``env=arm_capsule``, ``explore.env_steps=200000``,
``seed=3``, ``run_dir=PATH``, ``-m`` for a multirun sweep); ``agrl <stage> --help`` lists the
config. ``agrl recipe NAME [overrides]`` runs one of the paper's experiments (``recipes/NAME.yaml``:
its configurations x seeds as a Hydra multirun).
``agrl report RUNS_DIR... [--out DIR] [--group-by KEY ...]`` compares finished runs.
``agrl evaluate run_dir=DIR [targets=FILE.csv] [policy=auto|actor|student]`` evaluates a
run's trained policy on the targets of a CSV file (default: its held-out targets).
"""

from __future__ import annotations

import importlib.resources
import logging
import os
import re
import sys
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from omegaconf import DictConfig
from omegaconf.errors import OmegaConfBaseException

from agrl.artifacts import write_config
from agrl.conf.schema import config_errors, error_line, lever_overrides, with_lever_defaults
from agrl.factories import device_error
from agrl.launchers import launcher_choice, missing_launcher
from agrl.pipeline import STAGES as PIPELINE_STAGES
from agrl.pipeline import Pipeline, run_stages, summary_table
from agrl.policy import main_evaluate
from agrl.report import main_report

STAGES = (*PIPELINE_STAGES, "run", "recipe", "report", "evaluate")
RECIPES_DIR = Path(importlib.resources.files("agrl.recipes"))
CONF_DIR = Path(importlib.resources.files("agrl.conf"))
PLAIN_CHOICE = re.compile(r"[\w.-]+")  # not a sweep (a,b), a range(...) or an interpolation
USAGE = f"usage: agrl {{{'|'.join(STAGES)}}} [hydra overrides]   (agrl STAGE --help: the config)"
CONFIG_ERROR = 2  # exit status of a bad command line or config, as argparse uses

log = logging.getLogger(__name__)


def _configure_logging() -> None:
    """Shows agrl's messages (``logging.getLogger(__name__)`` in each module) on stdout as plain
    lines, and writes them to the job's log file when Hydra opened one (``cli.log`` in the run
    directory, with its timestamps); idempotent, for a process that runs several commands."""
    console = logging.StreamHandler(sys.stdout)
    console.setFormatter(logging.Formatter("%(message)s"))
    # Hydra's job logging has already configured the root logger: its file handler is reused
    # and its console left out, which would print each line a second time with a prefix.
    files = [h for h in logging.getLogger().handlers if isinstance(h, logging.FileHandler)]
    agrl_log = logging.getLogger("agrl")
    agrl_log.handlers = [console, *files]
    agrl_log.setLevel(logging.INFO)
    agrl_log.propagate = False


def _check_config(cfg: DictConfig) -> None:
    """Raises ValueError naming every value of ``cfg`` the config schema refuses, and a
    ``device`` this machine does not have (it would fail deep inside the first stage)."""
    errors = config_errors(cfg)
    unusable = device_error(cfg.device)
    if unusable is not None:
        errors.append(unusable)
    if errors:
        raise ValueError("bad config: " + "; ".join(errors))


def _group_choice_error(overrides: list[str]) -> str | None:
    """The first ``group=choice`` of ``overrides`` naming a choice that ``agrl/conf/group/``
    does not hold, in one line (Hydra would say it in ten). Hydra's own groups (``hydra/...``)
    are left to Hydra: its plugins add their choices."""
    for override in overrides:
        key, sep, value = override.lstrip("+").partition("=")
        group = CONF_DIR / key
        if not sep or key.startswith("hydra/") or not group.is_dir():
            continue
        if value == "null" or not PLAIN_CHOICE.fullmatch(value):
            continue
        if not (group / f"{value}.yaml").is_file():
            choices = ", ".join(sorted(p.stem for p in group.glob("*.yaml")))
            return f"{key}={value!r}: expected one of {choices}"
    return None


def _run(stage: str, cfg: DictConfig) -> None:
    _check_config(with_lever_defaults(cfg))
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    write_config(run_dir, cfg)
    names = run_stages(cfg) if stage == "run" else [stage]
    outcomes = Pipeline(cfg, run_dir).run(names)
    log.info("run directory: %s", run_dir)
    log.info("%s", summary_table(outcomes))


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``agrl`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip() + "\n\n" + USAGE)
        return 0 if argv else CONFIG_ERROR
    command = stage = argv[0]
    overrides = argv[1:]
    if stage == "report":  # compares finished runs: plain arguments, no Hydra config
        _configure_logging()
        return main_report(overrides)
    if stage == "evaluate":  # a finished run's policy on given targets: plain key=value
        _configure_logging()
        return main_evaluate(overrides)
    if stage not in STAGES:
        print(
            f"agrl: unknown stage {stage!r}: expected one of {', '.join(STAGES)}", file=sys.stderr
        )
        return CONFIG_ERROR
    if stage == "recipe":
        recipes = sorted(p.stem for p in RECIPES_DIR.glob("*.yaml"))
        if overrides[:1] in (["-h"], ["--help"]):
            print(f"usage: agrl recipe NAME [hydra overrides]; NAME in {recipes} ({RECIPES_DIR})")
            return 0
        if not overrides or overrides[0] not in recipes:
            given = repr(overrides[0]) if overrides else "no recipe"
            print(f"agrl recipe: {given}: expected one of {recipes}", file=sys.stderr)
            return CONFIG_ERROR
        name, overrides = overrides[0], overrides[1:]
        stage = "run"
        overrides = ["--config-dir", str(RECIPES_DIR), "--config-name", name, *overrides]
    overrides = lever_overrides(overrides)
    bad_choice = _group_choice_error(overrides)
    if bad_choice is not None:
        print(f"agrl {stage}: error: {bad_choice}", file=sys.stderr)
        return CONFIG_ERROR
    missing = missing_launcher(launcher_choice(overrides))
    if missing is not None:  # Hydra would only say that it finds no such config
        print(f"agrl {command}: {missing}", file=sys.stderr)
        return CONFIG_ERROR
    started = False

    def task(cfg: DictConfig) -> None:
        nonlocal started
        started = True
        _configure_logging()
        try:
            _run(stage, cfg)
        except ValueError as error:  # bad input in a file or setting: say what, not where
            print(f"agrl {stage}: error: {error}", file=sys.stderr)
            raise SystemExit(CONFIG_ERROR) from error

    saved_argv = sys.argv
    sys.argv = [f"agrl {stage}", *overrides]
    os.environ.setdefault("HYDRA_FULL_ERROR", "1")  # Hydra raises what it cannot compose
    try:
        hydra.main(config_path="conf", config_name="config", version_base=None)(task)()
    except (HydraException, OmegaConfBaseException) as error:
        if started:
            raise
        print(f"agrl {stage}: error: bad config: {error_line(error)}", file=sys.stderr)
        return CONFIG_ERROR
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else 1
        # Hydra exits with 1 when the overrides do not compose: that is the user's input.
        return CONFIG_ERROR if code == 1 and not started else code
    finally:
        sys.argv = saved_argv
    return 0
