"""The paper's scenarios as layered parameter files: everything a family or a case means
is in its file (``force_feedback`` included), so a scenario name means the same to the
runner, the stability report, the in-process API and the tests."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..topics import CONTROLLER_NODE, RECORDED_TOPICS, SIM_NODE
from .resources import config_path
from .schema import load_parameter_files

FAMILIES = ("paper", "recommended")
CASES = {
    "case1": ("case1.yaml",),
    "case2": ("case2.yaml",),
    "impact": ("case1.yaml", "impact.yaml"),
}


#: sensor profiles, ``config/sensor_<name>.yaml``, layered last
SENSOR_PROFILES = ("ideal", "realistic")


def scenario_files(family: str, case: str, sensor: str = "ideal") -> list[str]:
    """The parameter files of ``family`` x ``case`` with a sensor profile, in the order
    they are layered."""
    if family not in FAMILIES:
        raise ValueError(f"family = {family!r}: must be one of {list(FAMILIES)}")
    if case not in CASES:
        raise ValueError(f"case = {case!r}: must be one of {list(CASES)}")
    if sensor not in SENSOR_PROFILES:
        raise ValueError(f"sensor = {sensor!r}: must be one of {list(SENSOR_PROFILES)}")
    names = ("common.yaml", f"{family}.yaml", *CASES[case], f"sensor_{sensor}.yaml")
    return [config_path(name) for name in names]


def parse_scenario(name: str) -> tuple[str, str]:
    """'recommended/case1' -> ('recommended', 'case1'), validated."""
    family, _, case = name.partition("/")
    scenario_files(family, case)
    return family, case


# --- one scenario as processes: the runner's and the launch file's common plan ---------


@dataclass(frozen=True)
class LaunchArgument:
    """An argument of ``launch/scenario.launch.py`` (the runner's matching option is in
    ``tools/run_scenarios.py``; ``test/test_launch.py`` holds the two tables together)."""

    name: str
    default: str
    description: str
    choices: tuple[str, ...] = ()


FORCE_FEEDBACK_CHOICES = ("family", "on", "off")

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
)


def runner_overrides(duration: float, force_feedback: bool | None, record: bool) -> dict:
    """The parameter file layered last by the runner and the launch file: run length,
    start-up matching (the simulator waits for the controller and, recording, the recorder),
    sim time for the controller, and the force-feedback switch only when it overrides the
    family file."""
    sim = {"max_sim_time": float(duration), "wait_for_subscribers": 2 if record else 1}
    controller: dict = {"wait_for_subscribers": 1 if record else 0, "use_sim_time": True}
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
) -> ScenarioLaunch:
    """What ``run_scenarios`` starts for one scenario and ``scenario.launch.py`` launches;
    ``duration`` counts from the contact (the pre-contact phase comes first)."""
    if force_feedback not in FORCE_FEEDBACK_CHOICES:
        raise ValueError(
            f"force_feedback = {force_feedback!r}: must be one of {list(FORCE_FEEDBACK_CHOICES)}"
        )
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r}: must be a positive number of seconds")
    files = scenario_files(family, case, sensor)
    contact_time = load_parameter_files(files, SIM_NODE).get("grasp.contact_time", 0.0)
    switch = None if force_feedback == "family" else force_feedback == "on"
    return ScenarioLaunch(
        files=tuple(files),
        overrides=runner_overrides(contact_time + duration, switch, record),
        record=record,
        topics=tuple(topic.name for topic in RECORDED_TOPICS),
    )
