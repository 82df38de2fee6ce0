import os
import sys

# Headless MuJoCo rendering, also for a bare `pytest` run outside `make test`.
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _private_stage_cache(tmp_path_factory, monkeypatch):
    """Each test gets its own stage cache: no test reuses (or leaves) another's outputs."""
    monkeypatch.setenv("AGRL_CACHE_DIR", str(tmp_path_factory.mktemp("stage_cache")))


@pytest.fixture(autouse=True, scope="session")
def _absl_logs_to_the_real_stderr():
    """absl (dm_control's logging) binds its handler to the ``sys.stderr`` of its import, which
    under pytest is the capture file; Hydra's logging setup closes the handlers it replaces,
    and absl closes a stream that is not the current ``sys.stderr`` (capsys swaps it): that
    would close pytest's own capture. The real stderr is never closed."""
    from absl import logging as absl_logging

    absl_logging.get_absl_handler().python_handler.setStream(sys.__stderr__)
