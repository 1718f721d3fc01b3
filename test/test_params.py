"""The parameter layer without ROS: what it writes to disk for the nodes, and the bounds
it holds every value to."""

from __future__ import annotations

import hashlib
import os
import re
import stat
import tempfile
from pathlib import Path

import pytest
import yaml
from helpers import CHASER_URDF

from space_robot_impedance.params.common import urdf_file


def test_a_robot_description_goes_to_a_private_file_no_one_can_plant():
    """The text goes to a file created exclusively (0600) in a folder of this process's own
    (0700), never to a predictable name in the shared temporary directory: a file planted
    where the package once wrote it is not loaded."""
    text = Path(CHASER_URDF).read_text().replace('"joint1"', '"planted_check_joint1"')
    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    shared = Path(tempfile.gettempdir()) / "space_robot_impedance"
    shared.mkdir(exist_ok=True)
    planted = shared / f"robot_description_{digest}.urdf"
    planted.write_text("<robot name='planted'/>")
    try:
        path = Path(urdf_file({"robot_description": text, "urdf_path": ""}))
        assert path.read_text() == text
        assert path != planted and path.parent != shared
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
        assert stat.S_IMODE(os.stat(path.parent).st_mode) == 0o700
        assert urdf_file({"robot_description": text, "urdf_path": ""}) == str(path)
        other = urdf_file({"robot_description": text + " ", "urdf_path": ""})
        assert other != str(path) and Path(other).read_text() == text + " "
    finally:
        planted.unlink()


def _specs():
    from space_robot_impedance.params.controller import CONTROLLER_PARAMETERS
    from space_robot_impedance.params.recorder import RECORDER_PARAMETERS
    from space_robot_impedance.params.sim import SIM_PARAMETERS

    return (*SIM_PARAMETERS, *CONTROLLER_PARAMETERS, *RECORDER_PARAMETERS)


def test_every_double_parameter_is_bounded_and_its_default_within():
    for spec in _specs():
        doubles = isinstance(spec.default, float) or (
            isinstance(spec.default, list) and any(isinstance(x, float) for x in spec.default)
        )
        if doubles:
            assert spec.high is not None or spec.magnitude_limit is not None, spec.name
        if spec.name != "output":  # the recorder's has no default: it must be given
            assert spec.errors(spec.default) == [], spec.name


@pytest.mark.parametrize(
    "name, value, shown",
    [
        ("target.mass", 1e300, "must be within +-1e+06"),
        ("target.inertia", [1e300, 1.0, 1.0], "must be within +-1e+08"),
        ("grasp.tumble_rate", -1e300, "must be within +-10"),
        ("grasp.base_position", [0.0, 1e300, 0.0], "must be within +-10000"),
        ("gains.K_d", [1e300] * 6, "must be within +-1e+06"),
        ("grasp.contact_time", 1e300, "must be <= 60.0"),
        ("sensor.delay_periods", 10**9, "must be <= 10000"),
    ],
)
def test_a_huge_finite_value_is_refused_in_process_naming_it(tmp_path, name, value, shown):
    """The in-process loop reads the files through the same rows as the nodes: a typo of a
    few orders of magnitude is an error that names the parameter, never a start-up crash or
    a run in which the contact never comes."""
    from space_robot_impedance.params.scenarios import scenario_files
    from space_robot_impedance.params.schema import ParameterError
    from space_robot_impedance.study.loop.closed_loop import configs_from_files

    tree: dict = {}
    *parents, leaf = name.split(".")
    node = tree
    for part in parents:
        node = node.setdefault(part, {})
    node[leaf] = value
    override = tmp_path / "override.yaml"
    override.write_text(yaml.safe_dump({"/**": {"ros__parameters": tree}}))
    with pytest.raises(
        ParameterError, match=f"parameter '{re.escape(name)}' = .*{re.escape(shown)}"
    ):
        configs_from_files([*scenario_files("recommended", "case1"), str(override)])
