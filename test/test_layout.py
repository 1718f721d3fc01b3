"""The architecture as tests: the public API, one-way dependencies between the layers, a
core that imports no ROS, the linter, the licence."""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import REPO

PACKAGE = Path(REPO) / "space_robot_impedance"
PUBLIC_API = [
    "ClosedLoopResult",
    "Compound",
    "ControlStep",
    "ControllerSettings",
    "ForwardChain",
    "FreeFloatingPlant",
    "FreeFloatingRobot",
    "GraspConditions",
    "GraspedInertiaEstimator",
    "ImpedanceController",
    "ImpedanceGains",
    "ImpedanceLaw",
    "InvertedChain",
    "JointLimits",
    "NominalPrediction",
    "NominalPredictor",
    "ParameterError",
    "PlantDiverged",
    "RelativeKinematics",
    "RobotModelError",
    "RobotState",
    "Scenario",
    "SensorModel",
    "SerialChain",
    "StabilityReport",
    "StabilizationPlan",
    "TargetParams",
    "TaskReference",
    "contact_state",
    "forward_chain",
    "impedance_law",
    "inverted_chain",
    "load_parameter_files",
    "plan_stabilization",
    "predict_nominal",
    "relative_kinematics",
    "rotate6",
    "run_closed_loop",
    "scenario_files",
    "stability_report",
]
# layer -> the package's layers it may import (besides itself)
ALLOWED = {
    "core": set(),
    "session": {"core"},
    "params": {"core", "topics"},
    "study": {"core", "params", "session", "topics", "protocol"},
    "topics": set(),
    "protocol": set(),
    "ros": {"core", "params", "session", "study", "topics", "protocol"},
    "tools": {"core", "params", "session", "study", "topics", "protocol", "ros"},
}
ROS_FREE = ("core", "session", "params", "study", "topics", "protocol")


def test_public_api_is_exactly_the_documented_list():
    import sim_node
    import space_robot_impedance

    assert sorted(space_robot_impedance.__all__) == sorted(PUBLIC_API)
    for name in PUBLIC_API:
        assert getattr(space_robot_impedance, name) is not None, name
    assert sim_node.__all__ == ["FreeFloatingPlant", "PlantDiverged", "SensorModel"]
    assert sim_node.FreeFloatingPlant is space_robot_impedance.FreeFloatingPlant
    api = (Path(REPO) / "docs" / "api.md").read_text()
    missing = [name for name in PUBLIC_API if f"`{name}`" not in api]
    assert not missing, f"not documented in docs/api.md: {missing}"


def _imports(path: Path) -> set[str]:
    """Absolute names of the package modules and external packages ``path`` imports."""
    module = ".".join(path.relative_to(REPO).with_suffix("").parts)
    package = (
        module.rsplit(".", 1)[0]
        if path.name != "__init__.py"
        else module.removesuffix(".__init__")
    )
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            found.add(name)
            found.update(f"{name}.{alias.name}" for alias in node.names)
    return found


def _layer(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return parts[0]


@pytest.mark.parametrize(
    "path",
    sorted(
        p for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE or p.name not in ("__init__.py",)
    ),
    ids=lambda p: str(p.relative_to(PACKAGE)),
)
def test_dependencies_run_one_way(path):
    layer = _layer(path)
    imports = _imports(path)
    assert not any(name.split(".")[0] == "sim_node" for name in imports), (
        f"{path.name} imports sim_node: nothing in the package imports the simulator back"
    )
    used = {
        name.split(".")[1]
        for name in imports
        if name.startswith("space_robot_impedance.") and len(name.split(".")) > 1
    }
    used.discard(layer)
    forbidden = {u for u in used if u in ALLOWED} - ALLOWED[layer]
    assert not forbidden, f"{layer}/{path.name} imports {sorted(forbidden)}"
    if layer in ROS_FREE:
        ros = sorted(
            name
            for name in imports
            if re.match(r"(rclpy|rcl_interfaces|rosidl|\w+_msgs|\w+_srvs)(\.|$)", name)
        )
        assert not ros, f"{path.name} is ROS-free but imports {ros}"


def _printed_by_a_fresh_interpreter(code: str) -> str:
    """What ``code`` prints in a new Python process started in the repository."""
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_the_ros_free_layers_load_no_ros_module():
    modules = sorted(
        ".".join(p.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__")
        for layer in ROS_FREE
        for p in (
            [PACKAGE / f"{layer}.py"]
            if (PACKAGE / f"{layer}.py").exists()
            else (PACKAGE / layer).rglob("*.py")
        )
    )
    code = (
        "import sys, importlib\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "import sim_node, sim_node.lockstep\n"
        "print(' '.join(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces')"
        " or m.split('.')[0].endswith(('_msgs', '_srvs'))))"
    )
    loaded = _printed_by_a_fresh_interpreter(code)
    assert loaded == "", f"ROS modules loaded by the ROS-free layers: {loaded}"


def test_the_recorder_loads_no_physics():
    """The bag recorder starts without Pinocchio and numba: its bag helpers import no core,
    and the package's public names load on first use."""
    code = (
        "import sys\n"
        "import space_robot_impedance.ros.bag_recorder, space_robot_impedance.tools.bag_reindex\n"
        "print(' '.join(m for m in ('pinocchio', 'numba') if m in sys.modules))"
    )
    loaded = _printed_by_a_fresh_interpreter(code)
    assert loaded == "", f"the recorder loads {loaded}"


def test_ruff_finds_nothing():
    ruff = shutil.which("ruff") or os.path.join(os.path.dirname(sys.executable), "ruff")
    out = subprocess.run(
        [ruff, "check", "--no-cache", "."], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_licence_matches_package_xml():
    licence = (Path(REPO) / "LICENSE").read_text()
    package_xml = (Path(REPO) / "package.xml").read_text()
    assert "<license>BSD-3-Clause</license>" in package_xml
    assert licence.startswith("BSD 3-Clause License")
    assert (PACKAGE / "py.typed").exists()


def test_the_readme_records_every_topic_the_runner_records():
    """The full-install ``ros2 bag record`` command lists what the package's recorder and the
    launch file record, over the recorder's transport: a bag from it makes the same figures
    and verdicts."""
    from space_robot_impedance.params.resources import RECORDER_TRANSPORT
    from space_robot_impedance.topics import RECORDED_TOPICS

    readme = (Path(REPO) / "README.md").read_text().replace("\\\n", " ")
    ((variable, value),) = RECORDER_TRANSPORT.items()
    start = f"{variable}={value} ros2 bag record"
    (command,) = [line for line in readme.splitlines() if line.startswith(start)]
    listed = [word for word in command.split() if word.startswith("/")]
    assert sorted(listed) == sorted(topic.name for topic in RECORDED_TOPICS)


def test_every_tool_shows_its_defaults_in_its_help(monkeypatch):
    """Each tool's parser is the shared one, whose help adds every option's default (unless
    the help already speaks of it, or there is none to show)."""
    import argparse
    import importlib

    from space_robot_impedance.tools.cli import DefaultsHelpFormatter

    parsers = []

    def caught(self, args=None, namespace=None):
        parsers.append(self)
        raise SystemExit(0)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", caught)
    tools = sorted(
        p.stem for p in (PACKAGE / "tools").glob("*.py") if p.stem not in ("__init__", "cli")
    )
    for name in tools:
        module = importlib.import_module(f"space_robot_impedance.tools.{name}")
        with pytest.raises(SystemExit):
            module.main([]) if "argv" in module.main.__code__.co_varnames else module.main()
        assert parsers and parsers[-1].prog == name, name
        assert parsers[-1].formatter_class is DefaultsHelpFormatter, name
        parsers.clear()
    parser = argparse.ArgumentParser(formatter_class=DefaultsHelpFormatter)
    parser.add_argument("--rate", type=float, default=2.5, help="the rate [Hz]")
    parser.add_argument("--name", default="", help="a name")
    parser.add_argument("--jobs", type=int, default=2, help="jobs (default: the cores)")
    text = parser.format_help()
    assert "the rate [Hz] (default: 2.5)" in text
    assert "a name\n" in text and "(default: the cores)" in text and "(default: 2)" not in text
