"""colcon build puts the executables where `ros2 run` looks and the configs where
get_package_share_directory looks; the installed package finds its config through ament."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from ros_harness import REPO

pytestmark = [pytest.mark.ros, pytest.mark.slow]

EXECUTABLES = (
    "free_floating_sim",
    "impedance_controller",
    "impedance_controller_managed",
    "bag_recorder",
    "run_scenarios",
    "plot_figures",
    "bag_reindex",
    "stability_report",
    "envelope_report",
    "sweep",
    "render",
    "compile_kernels",
)


def test_colcon_build_layout(tmp_path):
    colcon = os.path.join(os.path.dirname(sys.executable), "colcon")
    assert os.access(colcon, os.X_OK), "colcon is installed by requirements.txt"
    source = tmp_path / "src" / "space_robot_impedance"
    shutil.copytree(
        REPO,
        source,
        ignore=shutil.ignore_patterns(
            ".git",
            ".venv",
            "build",
            "install",
            "log",
            "runs",
            "__pycache__",
            "*.egg-info",
            ".pytest_cache",
        ),
    )
    build = subprocess.run(
        [colcon, "build", "--base-paths", "src"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    prefix = tmp_path / "install" / "space_robot_impedance"
    for name in EXECUTABLES:
        assert os.access(prefix / "lib" / "space_robot_impedance" / name, os.X_OK), name
    share = prefix / "share" / "space_robot_impedance"
    for name in (
        "package.xml",
        "config/chaser.urdf",
        "config/common.yaml",
        "config/fastdds.xml",
        "config/recommended.yaml",
        "config/case1.yaml",
        "config/impact.yaml",
        "config/sweeps/target_uncertainty.yaml",
        "config/sweeps/monte_carlo.yaml",
        "config/robots/orbiter6/orbiter6.urdf",
        "config/robots/orbiter6/orbiter6.yaml",
        "config/viewers/space_robot_impedance.rviz",
        "config/viewers/space_robot_impedance.foxglove.json",
        "launch/scenario.launch.py",
    ):
        assert (share / name).is_file(), name
    assert (
        prefix / "share" / "ament_index" / "resource_index" / "packages" / "space_robot_impedance"
    ).is_file()
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = {**os.environ, "AMENT_PREFIX_PATH": str(prefix), "PYTHONPATH": str(site)}
    found = subprocess.run(
        [
            sys.executable,
            "-c",
            "from space_robot_impedance.params.resources import default_urdf, "
            "share_directory; import space_robot_impedance; print(share_directory()); "
            "print(space_robot_impedance.__file__)",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert found.returncode == 0, found.stderr
    share_dir, module = found.stdout.split()
    assert share_dir == str(share) and module.startswith(str(site))

    def installed(name: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(prefix / "lib" / "space_robot_impedance" / name), *args],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    # numba keys a kernel's cache by a hash of its source file's content, not by its path, so
    # the kernels this tree compiled (make setup) are valid for the installed copy: it loads
    # them instead of compiling its own for 40 s (any it does not find, it compiles)
    installed_cache = site / "space_robot_impedance" / "core" / "__pycache__"
    installed_cache.mkdir(exist_ok=True)  # made only by a first import of the installed core
    for cached in Path(REPO, "space_robot_impedance", "core", "__pycache__").glob("*.nb[ic]"):
        shutil.copy2(cached, installed_cache)
    compiled = installed("compile_kernels", timeout=900)
    assert compiled.returncode == 0 and "kernels compiled" in compiled.stdout, compiled.stderr
    report = installed("stability_report", "--scenario", "recommended/case1")
    assert report.returncode == 0 and "STABLE" in report.stdout, report.stdout + report.stderr
    for node in (
        "free_floating_sim",
        "impedance_controller",
    ):  # they start, read parameters, and say why they stop
        started = installed(node, "--ros-args", "-p", "ee_frame:=tool0")
        assert started.returncode == 2 and "no frame 'tool0'" in started.stderr, started.stderr
