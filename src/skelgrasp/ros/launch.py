"""Start a ROS 1 master on loopback and the ``skelgrasp`` node beside it, and stop them.

Used by ``make ros-demo``, the ROS tests and the latency benchmark: a real ``rosmaster`` on
127.0.0.1 at a free port, the node as its own process.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

STARTUP_TIMEOUT_S = 20.0
"""How long the master may take to answer."""
NODE_STARTUP_TIMEOUT_S = 120.0
"""How long the node may take to serve ``~detect``: a few seconds to import rospy and the
detector, far longer on a machine busy with other work."""
PROGRESS_EVERY_S = 10.0


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def ros_env(master_uri: str) -> dict[str, str]:
    """The environment of a process that talks to ``master_uri`` over loopback only."""
    env = dict(os.environ)
    env.update(ROS_MASTER_URI=master_uri, ROS_IP="127.0.0.1", ROS_HOSTNAME="127.0.0.1",
               PYTHONUNBUFFERED="1")
    env.pop("ROS_NAMESPACE", None)
    return env


def _wait(check: Callable[[], bool], what: str, process: subprocess.Popen, log: Path | None,
          timeout_s: float = STARTUP_TIMEOUT_S,
          progress: Callable[[float], None] | None = None) -> None:
    """Until ``check()``; ``progress(seconds waited)`` every :data:`PROGRESS_EVERY_S`."""
    start = time.monotonic()
    reported = 0
    while (waited := time.monotonic() - start) < timeout_s:
        if process.poll() is not None:
            tail = log.read_text()[-2000:] if log is not None and log.exists() else ""
            raise RuntimeError(f"{what} exited with status {process.returncode}: {tail}")
        if check():
            return
        if progress is not None and waited >= (reported + 1) * PROGRESS_EVERY_S:
            reported += 1
            progress(waited)
        time.sleep(0.05)
    where = f" (its log: {log})" if log is not None else ""
    raise RuntimeError(f"{what} did not come up within {timeout_s:g} s{where}")


def stop(process: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """SIGINT (a clean rospy shutdown), then SIGKILL if it lingers."""
    if process.poll() is None:
        process.send_signal(2)
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@contextlib.contextmanager
def master(log: Path | None = None) -> Iterator[str]:
    """A ``rosmaster --core`` on 127.0.0.1 at a free port; yields its URI."""
    import rosgraph

    port = free_port()
    uri = f"http://127.0.0.1:{port}/"
    out = log.open("w") if log is not None else subprocess.DEVNULL
    process = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=ros_env(uri),
                               stdout=out, stderr=subprocess.STDOUT)
    try:
        _wait(lambda: rosgraph.is_master_online(uri), "rosmaster", process, log)
        yield uri
    finally:
        stop(process)
        if log is not None:
            out.close()  # type: ignore[union-attr]


@contextlib.contextmanager
def node(master_uri: str, args: list[str] = (), log: Path | None = None,  # type: ignore[assignment]
         name: str = "/skelgrasp", timeout_s: float = NODE_STARTUP_TIMEOUT_S,
         progress: Callable[[float], None] | None = None) -> Iterator[subprocess.Popen]:
    """``skelgrasp ros ARGS`` against ``master_uri``, once its ``~detect`` service is up.

    The node serves ``~detect`` only once it is ready, so a caller may send frames at once.
    The node is stopped (:func:`stop`) when the context ends.

    Parameters
    ----------
    master_uri : str
        The ROS master's URI, ``http://127.0.0.1:PORT/``.
    args : list of str
        The ``skelgrasp ros`` command line after ``ros``.
    log : Path, optional
        Where the node's output goes (its tail is in the error where it fails); None:
        discarded.
    name : str
        The node's resolved name, whose ``/detect`` service is awaited.
    timeout_s : float, seconds
        How long the node may take to serve ``~detect``, or a :class:`RuntimeError`.
    progress : callable, optional
        Called with the seconds waited every :data:`PROGRESS_EVERY_S` while it is not up.

    Yields
    ------
    subprocess.Popen
        The node's process.
    """
    import rosgraph

    out = log.open("w") if log is not None else subprocess.DEVNULL
    process = subprocess.Popen([sys.executable, "-m", "skelgrasp.cli", "ros", *args],
                               env=ros_env(master_uri), stdout=out, stderr=subprocess.STDOUT)

    def up() -> bool:
        try:
            rosgraph.Master("/skelgrasp_launch", master_uri=master_uri).lookupService(
                f"{name}/detect")
        except Exception:  # noqa: BLE001 - not registered yet
            return False
        return True

    try:
        _wait(up, "the skelgrasp node", process, log, timeout_s, progress)
        yield process
    finally:
        stop(process)
        if log is not None:
            out.close()  # type: ignore[union-attr]
