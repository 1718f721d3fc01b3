"""Topic-level test harness: nodes as real processes, a test node in-process, deadlines.

Every test run gets its own ROS_DOMAIN_ID and localhost-only discovery, set before rclpy
is initialized, so nothing else on the machine interferes. Processes started here are
stopped (SIGINT, then SIGKILL) even when the test fails.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import contextmanager

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOMAIN_ID = str(1 + os.getpid() % 100)
ROS_ENV = {
    "ROS_DOMAIN_ID": DOMAIN_ID,
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    "RCUTILS_LOGGING_BUFFERED_STREAM": "0",
    "PYTHONUNBUFFERED": "1",
}
os.environ.update(ROS_ENV)


class NodeProcess:
    """A node started as ``python -m <module> --ros-args ...``, output kept in files."""

    def __init__(self, module: str, ros_args: list[str], name: str | None = None) -> None:
        self.module, self.name = module, name or module
        self._log = tempfile.NamedTemporaryFile(
            "w+", prefix=f"{self.name}-", suffix=".log", delete=False
        )
        self.process = subprocess.Popen(
            [sys.executable, "-m", module, "--ros-args", *ros_args],
            cwd=REPO,
            env={**os.environ, **ROS_ENV},
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def output(self) -> str:
        self._log.flush()
        with open(self._log.name) as handle:
            return handle.read()

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        if self.alive():
            self.process.send_signal(sig)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(5.0)
        return self.process.returncode


@contextmanager
def node_process(module: str, *ros_args: str, name: str | None = None):
    process = NodeProcess(module, list(ros_args), name)
    try:
        yield process
    finally:
        process.stop()


def params(**values) -> list[str]:
    """-p name:=value arguments; dots in names written as __ (target__mass=1.0)."""
    args = []
    for name, value in values.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        args += ["-p", f"{name.replace('__', '.')}:={text}"]
    return args


def spin_until(node, predicate: Callable[[], bool], timeout: float) -> bool:
    """Spin ``node`` until ``predicate()`` holds or ``timeout`` wall seconds pass."""
    import rclpy

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(50):  # drain what is ready before the (maybe costly) predicate
            rclpy.spin_once(node, timeout_sec=0.0)
        if predicate():
            return True
    return predicate()
