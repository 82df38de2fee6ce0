"""The runnable examples in the goal-model docstrings stay runnable."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "agrl.modules.goals.standardizer",
    "agrl.modules.goals.gaussian_mlp",
    "agrl.modules.goals.vae",
    "agrl.modules.goals.vqvae",
    "agrl.modules.goals.identity",
    "agrl.modules.goals.io",
    "agrl.modules.goals.registry",
    "agrl.modules.goals.training",
    "agrl.modules.goals.metrics",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name} has no example"
    assert result.failed == 0
