"""The launchers of a multirun (``agrl recipe``, ``agrl run -m``): ``hydra/launcher=joblib``
(the recipes' own), ``submitit_slurm``, ``submitit_local`` and ``ray``, with agrl's defaults.

All four are Hydra plugins; joblib's comes with agrl, the others with an extra of agrl
(``agrl[slurm]``, ``agrl[ray]``): :func:`missing_launcher` says which one a chosen launcher
needs, before Hydra runs.

The plugins store their configs in Hydra's ConfigStore under the names users type, and
``agrl/conf/hydra/launcher/`` holds yaml files of the same names with agrl's defaults. Hydra
would validate such a file against the stored config of its name by itself, a behaviour it
deprecates with a warning on every run. :func:`register_launcher_schemas` (run when
:mod:`agrl.conf` is imported) therefore moves each plugin's config to
``hydra/launcher/schema/<name>``, which agrl's file of that name extends through its defaults
list: the launcher is the plugin's, every key and value is checked against the plugin's
dataclass, and Hydra warns about nothing.

:func:`local_ray_head` starts a private Ray head on this machine, for trying the Ray
launcher (the tests and ``bench/launchers.py`` use it).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from hydra.core.config_store import ConfigStore
from hydra.core.plugins import Plugins

GROUP = "hydra/launcher"
SCHEMA_GROUP = f"{GROUP}/schema"


@dataclass(frozen=True)
class Launcher:
    """A launcher of agrl's: what it needs and where that comes from.

    Attributes:
        plugin: the module of its Hydra plugin.
        engine: the module of the library that runs the jobs.
        extra: the extra of agrl that installs both.
        title: its name in messages.
    """

    plugin: str
    engine: str
    extra: str
    title: str


_SUBMITIT = Launcher("hydra_plugins.hydra_submitit_launcher", "submitit", "slurm", "Submitit")
EXTRAS = {  # the launchers that an extra of agrl installs
    "submitit_slurm": _SUBMITIT,
    "submitit_local": _SUBMITIT,
    "ray": Launcher("hydra_plugins.hydra_ray_launcher", "ray", "ray", "Ray"),
}
LAUNCHERS = ("joblib", *EXTRAS)  # those with a file of agrl's defaults in hydra/launcher/


def launcher_choice(overrides: Sequence[str]) -> str | None:
    """The launcher that the command line's ``hydra/launcher=NAME`` chooses (the last one
    wins, as in Hydra), or ``None``."""
    choice = None
    for override in overrides:
        key, sep, value = override.lstrip("+").partition("=")
        if sep and key == GROUP:
            choice = value
    return choice


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a missing parent package, or a module set to None
        return False


def missing_launcher(choice: str | None) -> str | None:
    """What the launcher ``choice`` lacks to run, in one line (``None``: nothing, or not one
    of agrl's launchers)."""
    launcher = EXTRAS.get(choice or "")
    if launcher is None or (_importable(launcher.plugin) and _importable(launcher.engine)):
        return None
    return (
        f"{GROUP}={choice} needs the {launcher.title} launcher: "
        f"pip install 'agrl[{launcher.extra}]'"
    )


def register_launcher_schemas() -> None:
    """Moves each installed launcher plugin's config from ``hydra/launcher/<name>`` to
    ``hydra/launcher/schema/<name>``, where agrl's ``hydra/launcher/<name>.yaml`` extends it.

    Idempotent. Hydra's plugin scan runs first, here: it stores the plugins' configs, and it
    runs once per process, so none comes back after the move.
    """
    Plugins.instance()
    store = ConfigStore.instance()
    stored = store.repo  # the store's tree of groups: it has no method that removes
    for part in GROUP.split("/"):
        stored = stored.get(part, {})
    for name in LAUNCHERS:
        entry = stored.pop(f"{name}.yaml", None)
        if entry is not None:
            store.store(
                name=name,
                node=entry.node,
                group=SCHEMA_GROUP,
                package=entry.package,
                provider=entry.provider,
            )


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _session_processes(session: int) -> list[int]:
    """The live processes of the session ``session`` (Linux' ``/proc``)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            # pid (comm) state ppid pgrp session ...: comm may hold spaces, so split after ')'
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == session and fields[0] != "Z":
            found.append(int(entry.name))
    return found


def _wait_for_session(session: int, timeout_s: float) -> None:
    """Waits until the session ``session`` has no live process, or ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and _session_processes(session):
        time.sleep(0.2)


def end_session(leader: subprocess.Popen, grace_s: float = 5.0) -> None:
    """Ends every process of the session that ``leader`` leads (started with
    ``start_new_session=True``): SIGTERM to its group, then SIGKILL to what is left of the
    session after ``grace_s``, its descendants in other groups included.

    For a process that starts others: a launcher's jobs, a Ray head's GCS, raylet and
    workers. (``ray stop`` would end every Ray process of the user on the machine.)
    """
    with contextlib.suppress(ProcessLookupError):
        os.killpg(leader.pid, signal.SIGTERM)
    _wait_for_session(leader.pid, grace_s)
    for pid in _session_processes(leader.pid):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        leader.wait(timeout=grace_s)


@contextlib.contextmanager
def local_ray_head(
    num_cpus: int = 2,
    cwd: Path | None = None,
    env: Mapping[str, str] | None = None,
    startup_s: float = 120.0,
) -> Iterator[tuple[str, dict[str, str]]]:
    """A private Ray head on this machine, for trying ``hydra/launcher=ray``.

    Its ports are free ones, its files in a new temporary directory, and every process it
    started ends on exit, also when the body raises. Ray enforces token authentication, so
    the head gets a fresh token, which a driver passes in ``RAY_AUTH_TOKEN``.

    Args:
        num_cpus: the CPUs the head offers to tasks.
        cwd: where the head starts; its workers run jobs there (default: a temporary
            directory).
        env: the head's environment, which its workers inherit (default: this process').
        startup_s: how long to wait for the head to start.

    Yields:
        The head's address (``hydra.launcher.ray.init.address``) and the environment
        variables that a driver's process needs to connect.

    Raises:
        RuntimeError: the head did not start (its output in the message).
    """
    temp_dir = Path(tempfile.mkdtemp(prefix="agrl-ray-"))  # short: Ray's socket paths
    env_vars = {"RAY_AUTH_TOKEN": secrets.token_hex(16), "RAY_USAGE_STATS_ENABLED": "0"}
    port = _free_port()
    command = [
        str(Path(sys.executable).with_name("ray")),
        "start",
        "--head",
        "--block",
        "--node-ip-address=127.0.0.1",
        f"--port={port}",
        f"--num-cpus={num_cpus}",
        "--include-dashboard=false",
        "--disable-usage-stats",
        f"--temp-dir={temp_dir}",
        # the defaults are fixed ports, which another head on the machine may hold
        f"--ray-client-server-port={_free_port()}",
        f"--dashboard-agent-listen-port={_free_port()}",
    ]
    output = temp_dir / "head.log"
    with open(output, "w") as log:
        head = subprocess.Popen(
            command,
            cwd=cwd or temp_dir,
            env={**(os.environ if env is None else env), **env_vars},
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # its own session, ended whole by end_session
        )
    # A Ray worker ends without the cleanup of a normal exit, which leaves in /dev/shm the
    # named semaphores that joblib's loky made in its jobs, named after it: the head's
    # processes are noted while it runs, and those files removed after it.
    members: set[int] = set()
    stopped = threading.Event()

    def note_members() -> None:
        while not stopped.wait(0.5):
            members.update(_session_processes(head.pid))

    watcher = threading.Thread(target=note_members, daemon=True)
    watcher.start()
    try:
        deadline = time.monotonic() + startup_s
        while "Ray runtime started" not in output.read_text():
            if head.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the Ray head did not start:\n{output.read_text()}")
            time.sleep(0.2)
        yield f"127.0.0.1:{port}", env_vars
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(head.pid, signal.SIGTERM)  # ray start then stops what it started
        _wait_for_session(head.pid, 30.0)
        end_session(head)  # what did not stop
        stopped.set()
        watcher.join()
        shutil.rmtree(temp_dir, ignore_errors=True)
        for pid in members:
            for leaked in Path("/dev/shm").glob(f"sem.loky-{pid}-*"):
                leaked.unlink(missing_ok=True)
