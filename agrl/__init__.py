"""agrl: Autonomous Goal Representation Learning on TorchRL.

The pipeline (explore -> discover -> learn -> evaluate -> report) lives here; the reusable
TorchRL parts live in :mod:`agrl.modules` and the robots in :mod:`agrl.envs`.
"""

import importlib.metadata

from agrl.run_dirs import register_resolvers

__version__ = importlib.metadata.version("agrl")  # pyproject.toml's, as installed

register_resolvers()  # the configs' ${agrl_run_dir:...}, wherever they are composed


def __getattr__(name: str):
    """``agrl.load_policy`` and ``agrl.Policy`` (:mod:`agrl.policy`), imported on first use:
    ``import agrl.modules`` stays free of the pipeline's imports."""
    if name in ("load_policy", "Policy"):
        from agrl import policy

        return getattr(policy, name)
    raise AttributeError(f"module 'agrl' has no attribute {name!r}")
