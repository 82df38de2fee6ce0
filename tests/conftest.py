import os

# Headless MuJoCo rendering, also for a bare `pytest` run outside `make test`.
os.environ.setdefault("MUJOCO_GL", "egl")
