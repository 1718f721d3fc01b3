"""The process runner: each scenario's simulator, controller and recorder as separate
processes, the way ``ros2 run`` starts them, in lock-step to the end, stopped cleanly,
judged from its bag.

:func:`run_one` runs one scenario in the ROS domain of a status node; :func:`run_all` runs
a :class:`StudyRequest`'s scenarios, ``jobs`` at a time, each in its own domain
(``ROS_DOMAIN_ID``, the next, ...). A lock-step run waits on its messages' latency more
than it computes, so two share two cores well, and lock-step makes each bag the same
whatever the load. A child that dies fails its run with its output; nothing waits without
a deadline. ``run_scenarios`` is the command line over it.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_EXCEPTION, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass

import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from .. import topics
from ..params.resources import dds_environment, recorder_environment
from ..params.scenarios import CASES, FAMILIES, parse_scenario
from ..params.schema import load_parameter_files
from ..study.loop.closed_loop import configs_from_files
from ..study.loop.verdict import run_events
from ..study.pictures.animation import render_capture
from ..study.runs.bag_analysis import (
    RunData,
    judge_run,
    lost_messages,
    read_description,
    read_run,
    summarize,
    telemetry_count,
)
from ..study.runs.progress import Progress
from ..study.runs.scenario_launch import RUN_CPU_DMA_LATENCY, scenario_launch
from ..topics import PLANT_COUNTERS
from ..topics import SIM_COUNTERS as COUNTERS

COMPOSED = topics.COMPOSED_EXECUTABLE  # the three nodes in one process (sim_node.composed)
EXECUTABLES = {
    topics.SIM_NODE: "sim_node.free_floating_sim",
    topics.CONTROLLER_NODE: "space_robot_impedance.ros.impedance_controller",
    topics.RECORDER_NODE: "space_robot_impedance.ros.bag_recorder",
    COMPOSED: "sim_node.composed",
}
# a faithful lock-step run has none of these (late answers were waited for: the bag is the
# same whatever the load, so they are listed in the table but do not fail the job)
UNCLEAN = ("timeouts", "rejected_commands", "lost_messages")
ALL_SCENARIOS = [f"{family}/{case}" for family in FAMILIES for case in CASES]
#: a lock-step run keeps about one core and a quarter busy (it waits on its two hops):
#: two at once on two cores finish in less time than one after the other
DEFAULT_JOBS = 2
MAX_JOBS = 8
#: The runner's own Pinocchio and matplotlib work (a run's configurations; reading, judging
#: and drawing its bag), one run's thread at a time: Pinocchio's URDF parser releases the GIL
#: and is not safe beside another thread's Pinocchio calls, and matplotlib is not
#: thread-safe. The children run meanwhile.
IN_PROCESS_WORK = threading.Lock()
MAX_DOMAIN_ID = 232  # the highest domain id that DDS maps to ports on every vendor


class RunFailed(RuntimeError):
    pass


def executable(name: str) -> list[str]:
    """The installed executable: ``<prefix>/lib/space_robot_impedance/<name>`` (colcon, a
    ROS install), else on PATH (a venv), else ``python -m <module>``."""
    ament = os.path.join(sys.prefix, "lib", "space_robot_impedance", name)
    for candidate in (ament, shutil.which(name)):
        if candidate and os.access(candidate, os.X_OK):
            return [candidate]
    return [sys.executable, "-m", EXECUTABLES[name]]


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the runner dies, even by SIGKILL (Linux
    ``PR_SET_PDEATHSIG``), so no node outlives it; SIGTERM closes a bag whole."""
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Child:
    def __init__(
        self, name: str, args: list[str], log_path: str, env: dict, own: Sequence[str] = ()
    ) -> None:
        """``own``: the executable's arguments, before ``--ros-args args``."""
        self.name, self.log_path = name, log_path
        self._log = open(log_path, "w")
        self.process = subprocess.Popen(
            executable(name) + [*own, "--ros-args", *args],
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )

    def check(self) -> None:
        if self.process.poll() is not None:
            raise RunFailed(
                f"{self.name} exited with status {self.process.returncode}:\n{self.output()}"
            )

    def output(self) -> str:
        self._log.flush()
        with open(self.log_path) as handle:
            return handle.read()

    def stop(self, timeout: float = 15.0) -> int | None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(5.0)
        self._log.close()
        return self.process.returncode


def run_one(
    scenario: str,
    out: str,
    duration: float,
    force_feedback: bool | None = None,
    record: bool = True,
    status_node=None,
    timeout_factor: float = 20.0,
    sensor: str = "ideal",
    stop: threading.Event | None = None,
    progress_position: int = 0,
    capture_frames: int = 0,
    judge: bool = True,
    cpu_dma_latency: int = RUN_CPU_DMA_LATENCY,
    params_files: Sequence[str] = (),
    composed: bool = False,
) -> tuple[dict, RunData | None]:
    """One scenario: its three nodes started in ``status_node``'s ROS domain (the children
    inherit ``ROS_DOMAIN_ID`` = that node's domain), run to the end, stopped, judged, and its
    capture rendered (``capture_frames`` frames, 0 = none) while the other runs go on.
    ``stop``, when set, ends the run as an interrupt does (another run of the same job
    failed). ``judge=False``: the bag is recorded but not read (a benchmark of the run).
    ``params_files`` are the user's, layered after the scenario's. ``composed``: the nodes as
    one process (``composed``), the same messages."""
    family, case = parse_scenario(scenario)
    folder = os.path.join(out, f"{family}_{case}")
    os.makedirs(folder, exist_ok=True)
    switch = "family" if force_feedback is None else ("on" if force_feedback else "off")
    plan = scenario_launch(
        family, case, sensor, duration, switch, record, cpu_dma_latency, params_files
    )
    files = list(plan.files)
    # the run lasts `duration` from the contact: the pre-contact phase comes first
    contact_time = load_parameter_files(files, topics.SIM_NODE).get("grasp.contact_time", 0.0)
    overrides = os.path.join(folder, "overrides.yaml")
    with open(overrides, "w") as handle:
        handle.write("# written by run_scenarios, layered last\n")
        yaml.safe_dump(plan.overrides, handle, sort_keys=False)
    with IN_PROCESS_WORK:
        sim, config = configs_from_files([*files, overrides])
    controller_values = config.values
    copies = run_folder_copies(files, folder)
    for path, copy in zip(files, copies, strict=True):
        shutil.copy(path, copy)
    params = [arg for path in [*files, overrides] for arg in ("--params-file", path)]
    bag = os.path.join(folder, "bag")
    if os.path.exists(bag):
        shutil.rmtree(bag)
    env, drain_time = dds_environment(
        {**os.environ, "ROS_DOMAIN_ID": str(status_node.context.get_domain_id())}
    )
    executor = SingleThreadedExecutor(context=status_node.context)
    status: dict = {}
    subscription = status_node.create_subscription(
        String,
        topics.SIM_STATUS.name,
        lambda m: status.update(json.loads(m.data)),
        QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
    )
    children: list[Child] = []
    start = time.monotonic()

    def check() -> None:
        """Raise when the job is ending or a child has died (named by its scenario: another
        run may be going beside this one)."""
        if stop is not None and stop.is_set():
            raise KeyboardInterrupt
        try:
            for child in children:
                child.check()
        except RunFailed as error:
            raise RunFailed(f"{scenario}: {error}") from None

    progress = Progress(duration, "s", desc=scenario, position=progress_position)
    try:
        if composed:
            own = ["--record", bag] if record else []
            log = os.path.join(folder, "composed.log")  # its recorder needs no transport
            children.append(Child(COMPOSED, params, log, env, own))
        if record and not composed:
            children.append(
                Child(
                    topics.RECORDER_NODE,
                    ["-p", f"output:={bag}"]
                    + ([] if drain_time is None else ["-p", f"drain_time:={drain_time}"]),
                    os.path.join(folder, "recorder.log"),
                    recorder_environment(env),
                )
            )
            # its bag open and its subscriptions made before anything is published (a
            # fixed wait was too short under load and too long when quiet)
            while status_node.count_subscribers(topics.JOINT_STATES.name) < 1:
                check()
                if time.monotonic() > start + 60.0:
                    raise RunFailed(f"{scenario}: the recorder did not subscribe within 60 s")
                time.sleep(0.05)
        if not composed:
            children.append(Child(topics.SIM_NODE, params, os.path.join(folder, "sim.log"), env))
            children.append(
                Child(topics.CONTROLLER_NODE, params, os.path.join(folder, "controller.log"), env)
            )
        deadline = start + 60.0 + timeout_factor * duration
        while not status.get("finished"):
            rclpy.spin_once(status_node, executor=executor, timeout_sec=0.2)
            check()
            if status.get("diverged"):
                raise RunFailed(
                    f"{scenario}: the simulation diverged at t = {status.get('sim_time')} s"
                )
            # the simulator's own clock of its stepping: its sim time and wall time of one instant
            stepping = status.get("stepping_wall_time", 0.0)
            if stepping > 0.5:
                progress.update_to(
                    round(max(0.0, status["sim_time"] - contact_time), 1),
                    rtf=f"{status['sim_time'] / stepping:.2f}",
                    timeouts=status.get("timeouts", 0),
                )
            if time.monotonic() > deadline:
                raise RunFailed(
                    f"{scenario}: not finished after {deadline - start:.0f} s of wall time"
                )
        wall = status["stepping_wall_time"]
    finally:
        progress.close()
        # recorder first: it takes what is still coming to it (bag_recorder's docstring) and
        # closes the bag with everything in it
        for child in children:
            child.stop()
        status_node.destroy_subscription(subscription)
        executor.shutdown()
    result = {
        "scenario": scenario,
        "sensor": sensor,
        "family": family,
        "case": case,
        "force_feedback": controller_values["force_feedback"],
        "wall_time": wall,
        "stepped_time": status["sim_time"],  # the pre-contact phase too
        "real_time_factor": status["sim_time"] / wall,
        **{name: status.get(name, 0) for name in (*COUNTERS, *PLANT_COUNTERS)},
        "folder": folder,
        "contact_time": contact_time,
        "parameter_files": [*copies, overrides],
    }
    if record and judge:
        if stop is not None and stop.is_set():  # the job ends: no judging, no capture
            raise KeyboardInterrupt
        with IN_PROCESS_WORK:  # the bag read, judged and drawn
            run = read_run(bag, contact_time)
            result.update(summarize(run, sim.robot, sim.target, controller_values["task_frame"]))
            steps = status.get("step", 0)
            telemetry = telemetry_count(
                steps,
                round(sim.values["control_period"] * 1e9),
                round(contact_time * 1e9),
                round(controller_values["telemetry_period"] * 1e9),
            )
            result["lost_messages"] = lost_messages(run, steps, telemetry)
            verdict = judge_run(
                run,
                sim.robot,
                sim.target,
                status,
                duration,
                controller_values["singularity_threshold"],
                task_frame=controller_values["task_frame"],
                plan_duration=config.values["planner.duration"] or config.make_plan().duration,
            )
            result["verdict"] = verdict.as_dict()
            diverged = [verdict.why_diverged] if verdict.diverged else []
            result["failed"] = verdict.failed + diverged
            result["bag"] = bag
            if capture_frames:
                result["capture"] = render_capture(
                    run,
                    read_description(bag),
                    os.path.join(folder, "capture.gif"),
                    frames=capture_frames,
                    title=f"{scenario}, {sensor} sensor",
                )
        return result, run
    return result, None


def _converged(verdict: dict) -> str:
    if verdict["converged"]:
        return "yes"
    return "too short" if verdict.get("too_short") else "no"


def results_table(results: list[dict]) -> str:
    """The markdown table ``run_scenarios`` prints; every event that makes a run unclean
    (zero-torque, late, rejected or saturated steps, stop contacts, speed-limit events,
    damped steps: :func:`.verdict.run_events`) is named with its count, so a run that had
    one never looks clean."""
    lines = [
        "| scenario | sensor | force feedback | final v error [m/s] | final ω error [rad/s] | "
        "peak / final force [N] | peak / final torque [N m] | peak joint torque [N m] | "
        "momentum drift | identified mass [kg], centre of mass error [m] | unclean events | "
        "wall [s] | RTF | converged | failed criteria |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---|---|",
    ]
    for r in results:
        verdict = r.get("verdict")
        events = ", ".join(run_events(r, verdict)) or "none"
        judged = f" {_converged(verdict)} | {', '.join(r['failed'])} |" if verdict else " | |"
        tail = f"{events} | {r['wall_time']:.0f} | {r['real_time_factor']:.2f} |{judged}"
        feedback = "on" if r["force_feedback"] else "off"
        if "final_velocity_error_linear" not in r:
            lines.append(f"| {r['scenario']} | {r['sensor']} | {feedback} | | | | | | | | {tail}")
            continue
        found = r.get("identification")
        identified = (
            f"{found['mass']:.1f} ({found['mass_error']:+.1%}), {found['com_error']:.3f}"
            if found
            else ""
        )
        lines.append(
            f"| {r['scenario']} | {r['sensor']} | {feedback} | "
            f"{r['final_velocity_error_linear']:.2e} | "
            f"{r['final_velocity_error_angular']:.2e} | {r['peak_force']:.3f} / "
            f"{r['final_force']:.3f} | "
            f"{r['peak_torque']:.3f} / {r['final_torque']:.3f} | {r['peak_joint_torque']:.2f} | "
            f"{r['momentum_drift']:.1e} | {identified} | {tail}"
        )
    return "\n".join(lines)


def run_folder_copies(files: Sequence[str], folder: str) -> list[str]:
    """Where each parameter file is copied in a run's folder: its own name, or with its
    place in the layering before it when an earlier file has that name already (a user's
    ``case1.yaml`` beside the package's)."""
    copies, taken = [], set()
    for index, path in enumerate(files):
        name = os.path.basename(path)
        if name in taken:
            name = f"{index}_{name}"
        taken.add(name)
        copies.append(os.path.join(folder, name))
    return copies


@dataclass(frozen=True)
class StudyRequest:
    """What :func:`run_all` runs: the scenarios (``FAMILY/CASE``), where it writes, and how.

    ``force_feedback`` None keeps the family file's; ``cpu_dma_latency`` [µs] is the CPUs'
    wake-up latency both nodes hold (-1 leaves the system alone); ``params_files`` are the
    user's, layered after each scenario's files; ``composed`` runs each scenario's nodes as
    one process."""

    scenarios: tuple[str, ...]
    out: str
    duration: float = 60.0
    force_feedback: bool | None = None
    record: bool = True
    sensor: str = "realistic"
    capture_frames: int = 100
    cpu_dma_latency: int = RUN_CPU_DMA_LATENCY
    jobs: int = DEFAULT_JOBS
    params_files: tuple[str, ...] = ()
    composed: bool = False


class Domain:
    """A ROS domain of one run at a time: the runner's context and status node in it."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(
            context=self.context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        # rosout off: its publisher is per process and per node name, and the runner logs nothing
        self.node = rclpy.create_node(
            topics.RUNNER_NODE, context=self.context, enable_rosout=False
        )

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def run_all(request: StudyRequest) -> tuple[list[dict], dict]:
    """Every scenario of ``request``, ``request.jobs`` at a time; the results in the order
    asked, and each recorded run by scenario. A failure or an interrupt stops the runs still
    going (their bags closed) and is raised."""
    jobs = min(request.jobs, len(request.scenarios))
    first = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    domains = [Domain(first + k) for k in range(jobs)]
    free = list(range(jobs))
    lock, stop = threading.Lock(), threading.Event()

    def one(name: str) -> tuple[dict, RunData | None]:
        with lock:
            slot = free.pop(0)
        try:
            return run_one(
                name,
                request.out,
                request.duration,
                request.force_feedback,
                request.record,
                domains[slot].node,
                sensor=request.sensor,
                stop=stop,
                progress_position=slot,
                capture_frames=request.capture_frames,
                cpu_dma_latency=request.cpu_dma_latency,
                params_files=request.params_files,
                composed=request.composed,
            )
        finally:
            with lock:
                free.append(slot)

    pool = ThreadPoolExecutor(jobs)
    futures: list[Future] = [pool.submit(one, name) for name in request.scenarios]
    try:
        while True:  # short waits: SIGINT and SIGTERM reach this thread between them
            done, pending = wait(futures, timeout=0.5, return_when=FIRST_EXCEPTION)
            if not pending or any(f.exception() is not None for f in done):
                break
        for future in futures:
            if future.done() and future.exception() is not None:
                raise future.exception()
        outcomes = [future.result() for future in futures]
    finally:
        stop.set()
        for future in futures:
            future.cancel()
        pool.shutdown(wait=True)
        for domain in domains:
            domain.close()
    results = [result for result, _ in outcomes]
    return results, {name: run for name, (_, run) in zip(request.scenarios, outcomes, strict=True)}
