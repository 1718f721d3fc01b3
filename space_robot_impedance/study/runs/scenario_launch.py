"""One scenario as processes: what ``run_scenarios`` starts and ``launch/scenario.launch.py``
launches, from one plan (:func:`scenario_launch`), and the launch file's arguments."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

from ...params.scenarios import CASES, FAMILIES, SENSOR_PROFILES, scenario_files
from ...params.schema import load_parameter_files
from ...topics import CONTROLLER_NODE, RECORDED_TOPICS, SIM_NODE


@dataclass(frozen=True)
class LaunchArgument:
    """An argument of ``launch/scenario.launch.py`` (the runner's matching option is in
    ``tools/run_scenarios.py``; ``test/test_launch.py`` holds the two tables together)."""

    name: str
    default: str
    description: str
    choices: tuple[str, ...] = ()


FORCE_FEEDBACK_CHOICES = ("family", "on", "off")
#: the runner's and the launch file's ``cpu_dma_latency`` for both nodes: idle CPUs poll
#: between lock-step steps, which takes lock-step with the recorder from about 0.75x to about
#: 1x real time on a 2-vCPU machine (``bench/probes/dds_experiments.py --cpu-latency``)
RUN_CPU_DMA_LATENCY = 0

LAUNCH_ARGUMENTS = (
    LaunchArgument("family", "recommended", "control law family", FAMILIES),
    LaunchArgument("case", "case1", "the paper's case", tuple(CASES)),
    LaunchArgument("sensor", "realistic", "sensor profile layered last", SENSOR_PROFILES),
    LaunchArgument(
        "force_feedback",
        "family",
        "family: as the family file says (paper off, recommended on)",
        FORCE_FEEDBACK_CHOICES,
    ),
    LaunchArgument("duration", "60.0", "simulation time from the contact [s]"),
    LaunchArgument("record", "true", "record a bag with ros2 bag record", ("true", "false")),
    LaunchArgument("bag", "", "bag folder ('' = <family>_<case>)"),
    LaunchArgument(
        "params_file",
        "",
        "a parameter file of yours (your arm, your target), layered after the scenario's",
    ),
    LaunchArgument(
        "composed",
        "false",
        "the simulator and the controller as nodes of one process (the composed executable)",
        ("true", "false"),
    ),
    LaunchArgument(
        "cpu_dma_latency",
        str(RUN_CPU_DMA_LATENCY),
        "the CPUs' wake-up latency both nodes hold [µs]: 0 keeps idle CPUs polling between "
        "lock-step steps (needs write access to /dev/cpu_dma_latency); -1 = leave it",
    ),
)


def runner_overrides(
    contact_time: float,
    duration: float,
    force_feedback: bool | None,
    record: bool,
    cpu_dma_latency: int,
    exit_at_end: bool = False,
) -> dict:
    """The parameter file layered last by the runner and the launch file: run length (the
    pre-contact phase, then ``duration``; the controller's nominal prediction as long as the
    run, not longer), start-up matching (the simulator waits for the controller and,
    recording, the recorder), ``/clock`` at the telemetry's 100 Hz (these runs are
    lock-step: no node's timer runs on it; a publication fewer per step for every reader),
    the CPU wake-up latency both nodes hold (``cpu_dma_latency``), and the force-feedback
    switch only when it overrides the family file (the controller's ``use_sim_time: true``
    is in common.yaml)."""
    sim = {
        "max_sim_time": float(contact_time + duration),
        "wait_for_subscribers": 2 if record else 1,
        "clock_period": 0.01,
        "cpu_dma_latency": int(cpu_dma_latency),
    }
    if exit_at_end:  # the launch file ends with the simulator; the runner stops its children
        sim["exit_at_end"] = True
    controller: dict = {
        "wait_for_subscribers": 1 if record else 0,
        "nominal_horizon": float(duration),
        "cpu_dma_latency": int(cpu_dma_latency),
    }
    if force_feedback is not None:
        controller["force_feedback"] = bool(force_feedback)
    return {
        SIM_NODE: {"ros__parameters": sim},
        CONTROLLER_NODE: {"ros__parameters": controller},
    }


@dataclass(frozen=True)
class ScenarioLaunch:
    """The processes of one scenario: every node's parameter files in order (the scenario's,
    then the overrides file) and the recorder's topics."""

    files: tuple[str, ...]
    overrides: dict
    record: bool
    topics: tuple[str, ...]


def scenario_launch(
    family: str,
    case: str,
    sensor: str,
    duration: float,
    force_feedback: str = "family",
    record: bool = True,
    cpu_dma_latency: int = RUN_CPU_DMA_LATENCY,
    params_files: Sequence[str] = (),
    exit_at_end: bool = False,
) -> ScenarioLaunch:
    """What ``run_scenarios`` starts for one scenario and ``scenario.launch.py`` launches;
    ``duration`` counts from the contact (the pre-contact phase comes first);
    ``params_files`` (the user's: an arm, a target) are layered after the scenario's files
    and before the run's overrides; ``exit_at_end``: the simulator exits at the run's end (the
    launch file's, which then shuts the rest down)."""
    if force_feedback not in FORCE_FEEDBACK_CHOICES:
        raise ValueError(
            f"force_feedback = {force_feedback!r}: must be one of {list(FORCE_FEEDBACK_CHOICES)}"
        )
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r}: must be a positive number of seconds")
    files = [*scenario_files(family, case, sensor), *map(os.path.abspath, params_files)]
    contact_time = load_parameter_files(files, SIM_NODE).get("grasp.contact_time", 0.0)
    switch = None if force_feedback == "family" else force_feedback == "on"
    return ScenarioLaunch(
        files=tuple(files),
        overrides=runner_overrides(
            contact_time, duration, switch, record, cpu_dma_latency, exit_at_end
        ),
        record=record,
        topics=tuple(topic.name for topic in RECORDED_TOPICS),
    )
