"""Topic-level test harness: nodes as real processes, a test node in-process, deadlines.

Every test session gets a ROS_DOMAIN_ID no other session on the host holds (a lock
file) and localhost-only discovery, set before rclpy is initialized, so nothing else on
the machine interferes; every process (this one too) has the package's Fast DDS profile, as
the runner's nodes have it; the nodes' logs go to a folder removed when the session ends.
Processes started here are stopped (SIGINT, then SIGKILL) even when the test fails.
"""

from __future__ import annotations

import atexit
import fcntl
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from contextlib import contextmanager

from space_robot_impedance.params.resources import FASTDDS_PROFILE, PROFILES_VARIABLE, config_path
from space_robot_impedance.ros.qos import STATE_QOS

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: the QoS of the tests' readers: as deep as the recorder's, so that a test process the other
#: workers starve for a moment does not lose a sample of the stream it checks
READER_QOS = STATE_QOS
LOCK_DIR = os.path.join(tempfile.gettempdir(), "space_robot_impedance-test-domains")


def _claim_domain_id() -> tuple[str, object]:
    """A ROS_DOMAIN_ID no other test session on this host holds: the first of 100, 108,
    ..., 196 whose lock file this process can lock (released when the process ends); the
    session holds the seven after it too, for ``run_scenarios --jobs`` (up to 8 domains
    from ROS_DOMAIN_ID on). The user's own ROS_DOMAIN_ID is left alone for their graph;
    SRI_TEST_DOMAIN_ID forces one."""
    if os.environ.get("SRI_TEST_DOMAIN_ID"):
        return os.environ["SRI_TEST_DOMAIN_ID"], None
    os.makedirs(LOCK_DIR, exist_ok=True)
    for domain in range(100, 200, 8):
        handle = open(os.path.join(LOCK_DIR, f"{domain}.lock"), "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return str(domain), handle
    raise RuntimeError(f"no free test ROS_DOMAIN_ID in 100..199 (locks in {LOCK_DIR})")


DOMAIN_ID, _DOMAIN_LOCK = _claim_domain_id()
ROS_ENV = {
    "ROS_DOMAIN_ID": DOMAIN_ID,
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    "RCUTILS_LOGGING_BUFFERED_STREAM": "0",
    "PYTHONUNBUFFERED": "1",
    PROFILES_VARIABLE: config_path(FASTDDS_PROFILE),
}
os.environ.update(ROS_ENV)
# the nodes' logs of this pytest process, removed when it ends
LOG_DIR = tempfile.mkdtemp(prefix="space_robot_impedance-test-logs-")
atexit.register(shutil.rmtree, LOG_DIR, True)
os.environ["ROS_LOG_DIR"] = LOG_DIR


class NodeProcess:
    """A node started as ``python -m <module> --ros-args ...``, output kept in files."""

    def __init__(
        self,
        module: str,
        ros_args: list[str],
        name: str | None = None,
        env: Mapping[str, str] | None = None,
        preexec_fn: Callable[[], None] | None = None,
    ) -> None:
        self.module, self.name = module, name or module
        self._log = tempfile.NamedTemporaryFile(
            "w+", prefix=f"{self.name}-", suffix=".log", delete=False, dir=LOG_DIR
        )
        self.process = subprocess.Popen(
            [sys.executable, "-m", module, "--ros-args", *ros_args],
            cwd=REPO,
            env={**os.environ, **ROS_ENV, **(env or {})},
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=preexec_fn,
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
def node_process(
    module: str,
    *ros_args: str,
    name: str | None = None,
    env: Mapping[str, str] | None = None,
    preexec_fn: Callable[[], None] | None = None,
):
    """``env``: variables set for this node on top of the tests' (a transport, say);
    ``preexec_fn``: run in the child before the node starts (a resource limit)."""
    process = NodeProcess(module, list(ros_args), name, env, preexec_fn)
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
        started = time.monotonic()
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() - started < 0.05:  # something was ready: drain the rest first
            for _ in range(50):  # before the (maybe costly) predicate
                rclpy.spin_once(node, timeout_sec=0.0)
        if predicate():
            return True
    return predicate()


# the controllers the tests start themselves (not through the runner) are not asserted on
# their nominal telemetry: 2 s of it, held after, instead of 60 s computed at every start-up
SHORT_NOMINAL = ("-p", "nominal_horizon:=2.0")


@contextmanager
def sim_and_controller(
    node,
    *extra: str,
    scenario=("recommended", "case1"),
    controller_args=(),
    controller="space_robot_impedance.ros.impedance_controller",
):
    """The sim, then -- once ``node``'s readers have matched it, so that they see every
    state from state 0 on -- the controller (module ``controller``, SHORT_NOMINAL)."""
    from space_robot_impedance.params.scenarios import scenario_files

    files = [arg for path in scenario_files(*scenario) for arg in ("--params-file", path)]
    with node_process("sim_node.free_floating_sim", *files, *extra) as sim:
        assert spin_until(
            node, lambda: node.count_publishers("/free_floating_sim/status") > 0, 30.0
        ), sim.output()
        spin_until(node, lambda: False, 0.5)
        with node_process(
            controller,
            *files,
            *SHORT_NOMINAL,
            *controller_args,
        ) as ctl:
            yield sim, ctl


def collect_joints(node) -> dict:
    """{stamp [ns]: positions and efforts} of the first /joint_states of each stamp that
    ``node`` receives (a state sent again has the same numbers; a stray comes later)."""
    import numpy as np
    from sensor_msgs.msg import JointState

    from space_robot_impedance.ros import conversions as conv

    seen: dict[int, np.ndarray] = {}
    node.create_subscription(
        JointState,
        "/joint_states",
        lambda m: seen.setdefault(conv.nanoseconds(m.header.stamp), np.r_[m.position, m.effort]),
        READER_QOS,
    )
    return seen


def sim_status(node) -> dict:
    """The simulator's newest ~/status (JSON), as ``node`` receives it."""
    import json

    from std_msgs.msg import String

    status: dict = {}
    node.create_subscription(
        String,
        "/free_floating_sim/status",
        lambda m: status.update(json.loads(m.data)),
        READER_QOS,
    )
    return status


def node_diagnostics(node, hardware_id: str = "free_floating_sim") -> list:
    """Every /diagnostics status of the node ``hardware_id`` that ``node`` receives."""
    from diagnostic_msgs.msg import DiagnosticArray

    statuses: list = []
    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: statuses.extend(s for s in m.status if s.hardware_id == hardware_id),
        READER_QOS,
    )
    return statuses


def diagnosed(node, statuses: list, level: int, text: str, timeout: float) -> bool:
    """A status of ``level`` whose message has ``text`` is among ``statuses``
    (:func:`node_diagnostics`) within ``timeout`` s of spinning ``node``."""
    return spin_until(
        node, lambda: any(s.level == level and text in s.message for s in statuses), timeout
    )
