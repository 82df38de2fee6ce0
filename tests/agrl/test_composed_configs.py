"""Every named run composes to the config pinned in ``composed_configs.json``: `make run`, each
env x goal space with its experiment, the experiments, and every job of every recipe (each
point of its ``hydra.sweeper.params``). A change of the config files that changes what one of
them trains shows here; after an intended change, ``python tests/agrl/test_composed_configs.py``
writes the file anew (review its diff)."""

import functools
import itertools
import json
from pathlib import Path
from typing import Any

import pytest
from hydra import compose, initialize_config_dir, initialize_config_module
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf

from agrl.cli import RECIPES_DIR
from agrl.conf.schema import with_lever_defaults

PINNED = Path(__file__).with_name("composed_configs.json")
BASE = "agrl run"  # the file holds this run whole and every other as its differences
VOLATILE = ("run_dir", "cache_dir")  # the date and the environment, not the run's settings
ENVS = ("diffdrive_dots", "diffdrive_maze", "diffdrive_alley", "arm_capsule")
# The experiment that holds each env's settings for a goal space (none: the files' defaults).
EXPERIMENTS = {
    ("diffdrive_dots", "vae"): "dots_distill",
    ("diffdrive_maze", "vae"): "maze",
    ("diffdrive_alley", "vae"): "alley",
    ("arm_capsule", "vae"): "arm",
    ("arm_capsule", "vqvae"): "arm_vqvae",
    ("arm_capsule", "joint"): "arm_joint",
}
RUNS: dict[str, list[str]] = {  # name -> overrides of agrl's config
    BASE: [],
    "make run": ["experiment=direct_distill"],
    "experiment=dots_distill": ["experiment=dots_distill"],
    **{f"reward={reward}": [f"reward={reward}"] for reward in ("log", "exp", "distance", "sparse")},
    **{
        f"env={env} goal_space={space}": [
            f"env={env}",
            f"goal_space={space}",
            *([f"experiment={EXPERIMENTS[env, space]}"] if (env, space) in EXPERIMENTS else []),
        ]
        for env in ENVS
        for space in ("vae", "vqvae", "joint")
    },
    **{
        f"experiment={e}": [f"experiment={e}"]
        for e in ("paper", "original", "direct", "direct_vqvae")
    },
    **{f"experiment={e}_arm": [f"experiment={e}_arm"] for e in ("paper", "original")},
    **{
        f"experiment=[{space},{e}]": [f"experiment=[{space},{e}]"]
        for e in ("paper", "original")
        for space in ("maze", "alley")
    },
}


def _flat(node: Any, prefix: str = "") -> dict[str, Any]:
    """``{"learn.her.ratio": 0.8, ...}``: every leaf of a resolved config under its dotted key."""
    if not isinstance(node, dict):
        return {prefix: node}
    return {k: v for key, value in node.items() for k, v in _flat(value, f"{prefix}{key}.").items()}


def _settings(cfg: DictConfig) -> dict[str, Any]:
    values = OmegaConf.to_container(with_lever_defaults(cfg), resolve=False)
    for key in (*VOLATILE, "hydra"):
        values.pop(key, None)
    resolved = OmegaConf.to_container(OmegaConf.create(values), resolve=True)
    return {key.removesuffix("."): value for key, value in _flat(resolved).items()}


def _sweep_points(params: DictConfig) -> list[list[str]]:
    """The jobs of a sweep, as Hydra's basic sweeper expands it: one override list each."""
    parsed = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.items()])
    choices = [
        [f"{o.get_key_element()}={v}" for v in o.sweep_string_iterator()]
        if o.is_sweep_override()
        else [o.input_line]
        for o in parsed
    ]
    return [list(point) for point in itertools.product(*choices)]


def _recipe_jobs() -> dict[str, tuple[str, list[str]]]:
    """``recipe <name>/<subdir>`` (the job's directory) -> (recipe, its sweep point)."""
    agrl_conf = "hydra.searchpath=[pkg://agrl.conf]"  # agrl recipe has it on its path
    jobs = {}
    with initialize_config_dir(str(RECIPES_DIR), version_base=None):
        for recipe in sorted(p.stem for p in RECIPES_DIR.glob("*.yaml")):
            params = compose(recipe, [agrl_conf], return_hydra_config=True).hydra.sweeper.params
            for point in _sweep_points(params):
                cfg = compose(recipe, [agrl_conf, *point], return_hydra_config=True)
                jobs[f"recipe {recipe}/{cfg.hydra.sweep.subdir}"] = (recipe, [agrl_conf, *point])
    return jobs


RECIPE_JOBS = _recipe_jobs()


def _composed(name: str) -> dict[str, Any]:
    if name in RECIPE_JOBS:
        recipe, overrides = RECIPE_JOBS[name]
        with initialize_config_dir(str(RECIPES_DIR), version_base=None):
            return _settings(compose(recipe, overrides))
    with initialize_config_module("agrl.conf", version_base=None):
        return _settings(compose("config", RUNS[name]))


def _typed(settings: dict[str, Any]) -> dict[str, str]:
    """Each value as JSON, where 1, 1.0 and true differ."""
    return {key: json.dumps(value) for key, value in settings.items()}


@functools.cache
def _pinned() -> dict[str, dict[str, Any]]:
    """Every pinned run's settings, the base's differences applied."""
    pinned = json.loads(PINNED.read_text())
    base = pinned.pop(BASE)
    runs = {BASE: base}
    for name, diff in pinned.items():
        settings = {k: v for k, v in base.items() if k not in diff["removed"]}
        runs[name] = settings | diff["changed"]
    return runs


def test_the_pinned_runs_are_the_named_ones():
    assert sorted(_pinned()) == sorted([*RUNS, *RECIPE_JOBS])


@pytest.mark.parametrize("name", sorted([*RUNS, *RECIPE_JOBS]))
def test_a_named_run_composes_to_its_pinned_config(name):
    settings = _composed(name)
    assert _typed(settings) == _typed(_pinned().get(name, {}))
    if name in RECIPE_JOBS:
        assert settings["recipe"] == RECIPE_JOBS[name][0] and settings["threads"] == 1


def _write_pinned() -> None:
    base = _composed(BASE)
    pinned: dict[str, Any] = {BASE: base}
    for name in [*RUNS, *RECIPE_JOBS]:
        if name != BASE:
            settings = _composed(name)
            new = _typed(settings).items() - _typed(base).items()
            changed = {key: settings[key] for key, _ in sorted(new)}
            pinned[name] = {"changed": changed, "removed": sorted(base.keys() - settings.keys())}
    PINNED.write_text(json.dumps(pinned, indent=1) + "\n")


if __name__ == "__main__":
    _write_pinned()
