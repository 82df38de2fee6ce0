"""The runnable examples in the goal-model docstrings stay runnable."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "agrl.modules.normalizer",
    "agrl.modules.gaussian_mlp",
    "agrl.modules.vae",
    "agrl.modules.vqvae",
    "agrl.modules.identity_goal_model",
    "agrl.modules.goal_model_io",
    "agrl.modules.goal_model_registry",
    "agrl.modules.goal_model_training",
    "agrl.modules.goal_metrics",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name} has no example"
    assert result.failed == 0
