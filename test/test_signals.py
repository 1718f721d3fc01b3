"""Ctrl-C and SIGTERM at any moment: each node's installed executable, started beside its
peers, is signalled at random moments -- while it imports, builds its model, waits for its
peers, runs lock-step or records -- and must exit with status 0 and print no traceback,
every time; so must its peers, stopped after it.

The moments are drawn from the instant the executable's own code runs: its SIGTERM handler
is installed, or the first extension module of the environment is mapped (whichever shows
first in ``/proc/<pid>``). Before that the interpreter is starting (its ``site`` module, the
``.pth`` files of the environment, 0.1-0.2 s here), which no program can guard."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import ros_harness  # noqa: F401  (this worker's ROS domain, for the processes started here)

from space_robot_impedance.params.scenarios import scenario_files

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BIN = Path(sys.executable).parent
SCENARIO = [
    arg for path in scenario_files("recommended", "case1") for arg in ("--params-file", path)
]
SHORT_NOMINAL = ["-p", "nominal_horizon:=2.0"]
#: the nodes, and the peers each is signalled beside
PEERS = {
    "free_floating_sim": ["impedance_controller"],
    "impedance_controller": ["free_floating_sim"],
    "impedance_controller_managed": ["free_floating_sim"],
    "bag_recorder": ["free_floating_sim", "impedance_controller"],
    "composed": [],  # the three in one process
}
TRIALS = 4
LATEST_MOMENT = 4.0  # s after the executable's first line: start-up, waiting, running


def _args(name: str, folder: Path) -> list[str]:
    if name == "bag_recorder":
        return ["--ros-args", "-p", f"output:={folder / 'bag'}"]
    if name == "composed":
        return ["--record", str(folder / "bag"), "--ros-args", *SCENARIO, *SHORT_NOMINAL]
    return ["--ros-args", *SCENARIO, *(SHORT_NOMINAL if "controller" in name else [])]


def _start(name: str, folder: Path) -> tuple[subprocess.Popen, Path]:
    log = folder / f"{name}.log"
    with open(log, "w") as handle:
        process = subprocess.Popen(
            [str(BIN / name), *_args(name, folder)],
            stdout=handle,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    return process, log


def _code_runs(pid: int) -> bool:
    """The executable's code runs: it catches SIGTERM (which Python itself leaves alone), or
    it has begun importing extension modules (which the interpreter's start-up does not)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        maps = Path(f"/proc/{pid}/maps").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False
    caught = int(next(line for line in status.splitlines() if line.startswith("SigCgt:"))[7:], 16)
    return bool(caught >> (signal.SIGTERM - 1) & 1) or "site-packages" in maps


def _ended_cleanly(process: subprocess.Popen, log: Path, sig: int, timeout: float) -> str | None:
    """None, or what went wrong."""
    process.send_signal(sig)
    try:
        process.wait(timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
        return f"still running {timeout:g} s after {signal.Signals(sig).name}"
    text = log.read_text()
    if process.returncode != 0 or "Traceback" in text:
        return f"status {process.returncode} after {signal.Signals(sig).name}: {text[-1500:]}"
    return None


@pytest.mark.timeout(TRIALS * 90)
@pytest.mark.parametrize("name", sorted(PEERS))
def test_a_node_signalled_at_any_moment_exits_cleanly(name, tmp_path):
    rng = random.Random(name)  # the same moments in every run of the suite
    for trial in range(TRIALS):
        folder = tmp_path / str(trial)
        folder.mkdir()
        peers = [_start(peer, folder) for peer in PEERS[name]]
        process, log = _start(name, folder)
        try:
            deadline = time.monotonic() + 60.0
            while not _code_runs(process.pid) and time.monotonic() < deadline:
                time.sleep(0.005)
            moment = rng.uniform(0.0, LATEST_MOMENT)
            sig = rng.choice((signal.SIGINT, signal.SIGTERM))
            time.sleep(moment)
            problem = _ended_cleanly(process, log, sig, 30.0)
            assert problem is None, f"{name}, trial {trial}, {moment:.2f} s: {problem}"
            for (peer, peer_log), peer_name in zip(peers, PEERS[name], strict=True):
                problem = _ended_cleanly(peer, peer_log, signal.SIGINT, 30.0)
                assert problem is None, f"peer {peer_name} of {name}, trial {trial}: {problem}"
        finally:
            for running, _ in (*peers, (process, log)):
                if running.poll() is None:
                    running.kill()
                    running.wait()
