"""agrl: Autonomous Goal Representation Learning on TorchRL.

The pipeline (explore -> discover -> learn -> evaluate -> report) lives here; the reusable
TorchRL parts live in :mod:`agrl.modules` and the robots in :mod:`agrl.envs`.
"""

__version__ = "0.1.0"

from agrl.run_dirs import register_resolvers

register_resolvers()  # the configs' ${agrl_run_dir:...}, wherever they are composed
