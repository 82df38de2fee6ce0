"""Checks a composed config against the defaults of its config groups, so that a mistyped
override (``learn.env_steps=abc``) fails at once with the key's name, not deep in a stage."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf


def _kind(value: Any) -> str | None:
    """The kind a default fixes for its key (``None``: anything goes, e.g. a null default)."""
    if value is None:
        return None
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int | float):
        return "number" if isinstance(value, float) else "int"
    if isinstance(value, str):
        return "str"
    if isinstance(value, list | tuple):
        return "list"
    if isinstance(value, dict):
        return "dict"
    return None


def _accepts(kind: str, value: Any) -> bool:
    if value is None:
        return True  # null switches an option off (e.g. a clamp)
    if kind == "number":
        return _kind(value) in ("int", "number")
    return _kind(value) == kind


def type_errors(cfg: DictConfig, reference: DictConfig) -> list[str]:
    """``key=value`` problems of ``cfg`` whose values differ in kind from ``reference``'s.

    Both configs are resolved first. Numbers accept ints where the default is a float;
    a ``null`` default accepts anything; keys absent from ``reference`` are not checked.
    """
    values = OmegaConf.to_container(cfg, resolve=True)
    defaults = OmegaConf.to_container(reference, resolve=True)
    errors: list[str] = []

    def walk(value: Any, default: Any, key: str) -> None:
        if isinstance(default, dict) and isinstance(value, dict):
            for name, sub_default in default.items():
                if name in value:
                    walk(value[name], sub_default, f"{key}.{name}" if key else name)
            return
        kind = _kind(default)
        if kind is not None and not _accepts(kind, value):
            expected = {"number": "a number", "int": "an integer", "list": "a list"}.get(
                kind, f"a {kind}"
            )
            errors.append(f"{key}={value!r}: expected {expected} (the default is {default!r})")

    walk(values, defaults, "")
    return errors


def choice_errors(cfg: DictConfig, choices: Mapping[str, Sequence[str]]) -> list[str]:
    """``key=value`` problems of ``cfg`` whose value is not one of ``choices[key]``.

    Keys are dotted paths (``"learn.loss_function"``); keys absent from ``cfg`` are skipped.
    """
    errors = []
    for key, allowed in choices.items():
        value = OmegaConf.select(cfg, key, default=None)
        if value is not None and value not in allowed:
            errors.append(f"{key}={value!r}: expected one of {', '.join(allowed)}")
    return errors


def range_errors(cfg: DictConfig, ranges: Mapping[str, tuple[float, float]]) -> list[str]:
    """``key=value`` problems of ``cfg`` whose number lies outside ``ranges[key]`` (closed).

    Keys are dotted paths (``"learn.her_ratio"``); keys absent from ``cfg`` and values that
    are not numbers (:func:`type_errors` names those) are skipped.
    """
    errors = []
    for key, (low, high) in ranges.items():
        value = OmegaConf.select(cfg, key, default=None)
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if number and not low <= value <= high:
            errors.append(f"{key}={value!r}: expected a value in [{low:g}, {high:g}]")
    return errors
