"""The key tables of ``docs/configuration.md``, generated from the schema's own descriptions.

Each table sits between ``<!-- schema:NAME -->`` and ``<!-- /schema:NAME -->`` in the file; the
prose around them is written by hand. A table lists a schema's keys (nested ones dotted), what
each allows (:func:`agrl.conf.schema.describe`), its default as the group's files compose it
(a lever's settings: the schema's own) and its description (the field's ``help``).
``python -m agrl.conf.reference`` rewrites the tables in place; the tests fail when the file
and the schema disagree.

Example:
    >>> from agrl.conf.reference import render_table
    >>> print(render_table("logger").splitlines()[2])
    | `backend` | one of csv, wandb, none | csv | wandb | csv: TorchRL's CSVLogger, ...
"""

from __future__ import annotations

import dataclasses
import json
import re
import typing
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_module
from omegaconf import MISSING, OmegaConf

from agrl.conf import schema

DOC = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"
MARKER = re.compile(r"(<!-- schema:(\w+) -->\n)(.*?)(<!-- /schema:\2 -->)", re.DOTALL)


@dataclasses.dataclass(frozen=True)
class Table:
    """One schema's keys, with the defaults of the config composed with ``columns``'
    overrides (one default column each) under the group ``node``."""

    schema: type
    node: str
    columns: dict[str, list[str]]


TABLES: dict[str, Table] = {
    "top": Table(schema.Config, "", {"default": []}),
    "diffdrive": Table(
        schema.DiffDriveConfig,
        "env",
        {
            "default (dots)": ["env=diffdrive_dots"],
            "maze": ["env=diffdrive_maze"],
            "alley": ["env=diffdrive_alley"],
        },
    ),
    "arm": Table(schema.ArmConfig, "env", {"default": ["env=arm_capsule"]}),
    "go_explore": Table(schema.GoExploreConfig, "explore", {"default": ["explore=go_explore"]}),
    "uniform": Table(schema.UniformConfig, "explore", {"default": ["explore=uniform"]}),
    "vae": Table(schema.VAEConfig, "goal_space", {"default": ["goal_space=vae"]}),
    "vqvae": Table(schema.VQVAEConfig, "goal_space", {"default": ["goal_space=vqvae"]}),
    "joint": Table(schema.JointConfig, "goal_space", {"default": ["goal_space=joint"]}),
    "learn": Table(
        schema.LearnConfig,
        "learn",
        {"default": [], "`experiment=paper`": ["experiment=paper"]},
    ),
    "levers": Table(schema.LearnConfig, "learn", {}),
    "distill": Table(schema.DistillConfig, "distill", {"default": []}),
    "logger": Table(
        schema.WandbLoggerConfig, "logger", {"default": [], "`logger=wandb`": ["logger=wandb"]}
    ),
}


def _value(value: Any) -> str:
    """A default as the YAML files write it."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return value
    return json.dumps(value)


def _composed(overrides: list[str], node: str) -> Any:
    """The config of ``overrides`` under ``node``, unresolved; at the top, each group as the
    name of its file."""
    with initialize_config_module("agrl.conf", version_base=None):
        cfg = compose("config", overrides=overrides, return_hydra_config=True)
    choices = dict(cfg.hydra.runtime.choices)
    values = OmegaConf.to_container(cfg, resolve=False)
    if node:
        return values[node]
    return {**values, **{key: choices[key] for key in values if key in choices}}


def _rows(kind: type, prefix: str = "") -> list[tuple[str, str, dict[str, Any], Any]]:
    """(dotted key, what it allows, metadata, the schema's default) of ``kind``'s keys, a
    nested settings node (the env's cell and waypoints) as its own dotted keys."""
    hints = typing.get_type_hints(kind)
    rows = []
    for field in dataclasses.fields(kind):
        key, meta = f"{prefix}{field.name}", dict(field.metadata)
        hint = schema.without_none(hints[field.name]) or hints[field.name]
        if "lever" in meta:
            rows.append((key, "settings or null", meta, None))
        elif "union" in meta or "schema" in meta:
            rows.append((key, "a group of settings", meta, dataclasses.MISSING))
        elif schema.is_dataclass_type(hint):
            rows.extend(_rows(hint, f"{key}."))
        else:
            allowed = schema.describe(hint, meta)
            if schema.without_none(hints[field.name]) is not None:
                allowed += ", or null"
            rows.append((key, allowed, meta, field.default))
    return rows


def _select(values: Any, key: str) -> Any:
    for part in key.split("."):
        if not isinstance(values, dict) or part not in values:
            return dataclasses.MISSING
        values = values[part]
    return values


def _line(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def render_table(name: str) -> str:
    """The markdown of :data:`TABLES`' table ``name`` (ending with a newline)."""
    table = TABLES[name]
    if name == "levers":
        return _render_levers(table.schema)
    composed = {column: _composed(o, table.node) for column, o in table.columns.items()}
    lines = [
        _line(["key", "allowed", *table.columns, "what it does"]),
        _line(["---"] * (len(table.columns) + 3)),
    ]
    for key, allowed, meta, _ in _rows(table.schema):
        if "lever" in meta:
            continue  # the levers' own table
        values = [_select(composed[column], key) for column in table.columns]
        first = values[0]
        cells = [_value(first) if first is not dataclasses.MISSING else "-"]
        cells += ["" if v == first else _value(v) for v in values[1:]]
        lines.append(_line([f"`{key}`", allowed, *cells, meta.get("help", "")]))
    return "\n".join(lines) + "\n"


def _render_levers(kind: type) -> str:
    """One row per lever of ``kind`` (null by default), then one per key of its settings
    with the schema's default ("required": the lever needs it given)."""
    lines = [_line(["key", "allowed", "default when on", "what it does"]), _line(["---"] * 4)]

    def add(lever_kind: type, prefix: str) -> None:
        for key, allowed, meta, default in _rows(lever_kind, prefix):
            if "lever" in meta:
                lines.append(_line([f"**`{key}`**", allowed, "null (off)", meta["help"]]))
                add(meta["lever"], f"{key}.")
            elif prefix:
                shown = "required" if default == MISSING else _value(default)
                lines.append(_line([f"`{key}`", allowed, shown, meta.get("help", "")]))

    add(kind, "")
    return "\n".join(lines) + "\n"


def render(text: str) -> str:
    """``text`` (``docs/configuration.md``) with each marked table generated anew."""

    def table(match: re.Match) -> str:
        return match.group(1) + render_table(match.group(2)) + match.group(4)

    return MARKER.sub(table, text)


def main() -> None:
    """Rewrites the tables of ``docs/configuration.md`` in place."""
    DOC.write_text(render(DOC.read_text()))


if __name__ == "__main__":
    main()
