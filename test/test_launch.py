"""``launch/scenario.launch.py``: its arguments are the runner's options (same defaults and
choices, so the two cannot drift), it launches what ``run_scenarios`` starts (one plan,
``scenario_launch``), and it is valid. ``launch`` has no PyPI wheel: where it is not
importable the file is parsed and checked; where it is, it is loaded and its arguments read."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest

from space_robot_impedance.params.scenarios import CASES, FAMILIES, scenario_files
from space_robot_impedance.params.schema import load_parameter_files
from space_robot_impedance.study.runs.scenario_launch import LAUNCH_ARGUMENTS, scenario_launch
from space_robot_impedance.topics import CONTROLLER_NODE, RECORDED_TOPICS, SIM_NODE

LAUNCH_FILE = Path(__file__).resolve().parents[1] / "launch" / "scenario.launch.py"
ARGUMENTS = {a.name: a for a in LAUNCH_ARGUMENTS}


def _runner_options() -> dict:
    pytest.importorskip("rclpy")  # the runner drives ROS processes
    from space_robot_impedance.tools.run_scenarios import build_parser

    return {action.dest: action for action in build_parser()._actions}


def test_the_launch_arguments_are_the_runners_options():
    options = _runner_options()
    assert set(ARGUMENTS) == {
        "family",
        "case",
        "sensor",
        "force_feedback",
        "duration",
        "record",
        "bag",
        "cpu_dma_latency",
        "params_file",
        "composed",
    }
    # --scenarios FAMILY/CASE: the launch's family x case, with the runner's choices
    assert ARGUMENTS["family"].choices == FAMILIES and ARGUMENTS["case"].choices == tuple(CASES)
    assert (
        f"{ARGUMENTS['family'].default}/{ARGUMENTS['case'].default}"
        in options["scenarios"].default
    )
    for name in ("sensor", "force_feedback"):
        assert ARGUMENTS[name].default == options[name].default, name
        assert ARGUMENTS[name].choices == tuple(options[name].choices), name
    assert float(ARGUMENTS["duration"].default) == options["duration"].default
    assert ARGUMENTS["record"].default == "true" and options["no_record"].default is False
    assert int(ARGUMENTS["cpu_dma_latency"].default) == options["cpu_dma_latency"].default == 0
    # one file of the user's in the launch, any number (repeated) in the runner
    assert ARGUMENTS["params_file"].default == "" and options["params_files"].default == []
    assert ARGUMENTS["composed"].default == "false" and options["composed"].default is False


def test_the_launch_plan_is_the_runners():
    plan = scenario_launch("paper", "impact", "realistic", 12.5, "on", record=True)
    assert list(plan.files) == scenario_files("paper", "impact", "realistic")
    contact = load_parameter_files(list(plan.files), SIM_NODE)["grasp.contact_time"]
    sim = plan.overrides[SIM_NODE]["ros__parameters"]
    controller = plan.overrides[CONTROLLER_NODE]["ros__parameters"]
    assert sim == {
        "max_sim_time": contact + 12.5,
        "wait_for_subscribers": 2,
        "clock_period": 0.01,
        "cpu_dma_latency": 0,
    }
    # the nominal prediction spans the run from the contact, as the runner's figures do
    assert controller == {
        "wait_for_subscribers": 1,
        "nominal_horizon": 12.5,
        "cpu_dma_latency": 0,
        "force_feedback": True,
    }
    assert plan.topics == tuple(t.name for t in RECORDED_TOPICS)
    # 'family' leaves the family file's switch alone; without a recorder nobody else waits
    quiet = scenario_launch("paper", "case1", "ideal", 5.0, "family", record=False)
    assert "force_feedback" not in quiet.overrides[CONTROLLER_NODE]["ros__parameters"]
    assert quiet.overrides[SIM_NODE]["ros__parameters"]["wait_for_subscribers"] == 1
    left = scenario_launch("paper", "case1", "ideal", 5.0, cpu_dma_latency=-1).overrides
    assert {left[node]["ros__parameters"]["cpu_dma_latency"] for node in left} == {-1}
    with pytest.raises(ValueError, match="force_feedback = 'maybe'"):
        scenario_launch("paper", "case1", "ideal", 5.0, "maybe")
    with pytest.raises(ValueError, match="duration"):
        scenario_launch("paper", "case1", "ideal", -1.0)
    with pytest.raises(ValueError, match="family = 'papr'"):
        scenario_launch("papr", "case1", "ideal", 5.0)


def test_the_launch_file_declares_every_argument_and_starts_the_four_processes():
    tree = ast.parse(LAUNCH_FILE.read_text())
    imported = {
        (node.module or "").split(".")[0]
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom)
    } | {
        alias.name.split(".")[0]
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
    }
    assert imported <= {"launch", "launch_ros", "space_robot_impedance", "os", "tempfile", "yaml"}
    names = {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}
    assert {"LAUNCH_ARGUMENTS", "scenario_launch", "generate_launch_description"} <= names | {
        f.name for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
    }
    strings = {
        n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
    }
    assert {"robot_state_publisher", "ros2", "bag", "record", "mcap", "--use-sim-time"} <= strings
    executables = {
        value.id if isinstance(value, ast.Name) else value.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "Node"
        for kw in node.keywords
        if kw.arg == "executable"
        # composed:=true: one executable or the other
        for value in (
            (kw.value.body, kw.value.orelse) if isinstance(kw.value, ast.IfExp) else (kw.value,)
        )
    }
    expected = {"SIM_NODE", "CONTROLLER_NODE", "robot_state_publisher", "COMPOSED_EXECUTABLE"}
    assert executables == expected
    # the launch ends with the simulator, which exits at the run's end (exit_at_end)
    calls = {getattr(n.func, "id", "") for n in ast.walk(tree) if isinstance(n, ast.Call)}
    assert {"RegisterEventHandler", "OnProcessExit", "EmitEvent", "Shutdown"} <= calls
    handler = next(
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "OnProcessExit"
    )
    target = {kw.arg: kw.value for kw in handler.keywords}["target_action"]
    assert isinstance(target, ast.Name) and target.id == "simulator"
    plan = scenario_launch("recommended", "case1", "ideal", 1.0, exit_at_end=True)
    assert plan.overrides[SIM_NODE]["ros__parameters"]["exit_at_end"] is True
    if (
        importlib.util.find_spec("launch") is None
        or importlib.util.find_spec("launch_ros") is None
    ):
        return  # a full ROS install also loads it:
    spec = importlib.util.spec_from_file_location("scenario_launch_file", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    declared = [
        entity.name
        for entity in module.generate_launch_description().entities
        if type(entity).__name__ == "DeclareLaunchArgument"
    ]
    assert declared == [a.name for a in LAUNCH_ARGUMENTS]


def test_the_ros_page_lists_every_launch_argument_with_its_default():
    page = (LAUNCH_FILE.parents[1] / "docs" / "ros.md").read_text()
    for argument in LAUNCH_ARGUMENTS:
        assert f"| `{argument.name}` | `{argument.default}` |" in page, argument.name
