"""The rows both nodes share (robot, contact state, a grasped body) and the objects they
build. Parameter files put these under ``/**``, so that the simulator (actual grasp) and
the controller (expected grasp) read one set of numbers."""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
from typing import Any

from ..core.grasp import GraspConditions
from ..core.model import FreeFloatingRobot, TargetParams
from .resources import config_path, default_urdf
from .schema import (
    ParameterError,
    ParamSpec,
    each,
    finite,
    length,
    non_negative,
    nonzero_vector,
    positive,
    unit_quaternion,
)

_positive_each = each(lambda x: x > 0, "must be > 0")


def _latency(value: int) -> str | None:
    return None if value == -1 or 0 <= value <= 2_000_000_000 else "must be -1 or 0..2e9 µs"


COMMON_PARAMETERS = (
    ParamSpec(
        "urdf_path",
        "",
        "URDF of the chaser; '' = the package's config/chaser.urdf; a "
        "relative name is looked up in the package's config/",
    ),
    ParamSpec(
        "robot_description",
        "",
        "URDF text instead of urdf_path (xacro output, as robot_state_publisher takes it)",
    ),
    ParamSpec("ee_frame", "ee", "end-effector frame of the URDF, also the wrist sensor frame"),
    ParamSpec(
        "world_frame",
        "world",
        "inertial frame id: of the simulator's odometry and markers, of the controller's "
        "inertial task frame and world-axes telemetry",
    ),
    ParamSpec(
        "grasp.base_position",
        [0.0, 0.0, 0.0],
        "base origin at contact, world [m]",
        (length(3), finite),
        limit=1e4,
    ),
    ParamSpec(
        "grasp.base_orientation",
        [0.0, 0.0, 0.0, 1.0],
        "base quaternion (x, y, z, w) at contact",
        (length(4), finite, unit_quaternion),
    ),
    ParamSpec(
        "grasp.joint_positions",
        [0.2, 0.5, 0.3, 1.5, -0.3, -0.5, 0.1],
        "joint angles at contact [rad], URDF order",
        (finite,),
        limit=100.0,
    ),
    ParamSpec(
        "grasp.tumble_rate",
        0.05,
        "target angular speed at contact that the planner expects [rad/s]",
        (finite,),
        limit=10.0,
    ),
    ParamSpec(
        "grasp.tumble_axis",
        [0.0, 1.0, 0.0],
        "tumble axis, world",
        (length(3), finite, nonzero_vector),
    ),
    ParamSpec(
        "grasp.contact_time",
        0.0,
        "sim time of the grasp [s]: before it the wrist sensor carries nothing (the plant is "
        "held at the contact state) and the controller tares the sensor; 0 = no pre-contact "
        "phase; range [0, 60]",
        (finite, non_negative),
        low=0.0,
        high=60.0,
    ),
    ParamSpec(
        "control_period",
        0.001,
        "period of the published states and of the commands [s]; a "
        "whole multiple of physics_dt, at most 0.1",
        (finite,),
        low=1e-5,
        high=0.1,
    ),
    ParamSpec(
        "cpu_dma_latency",
        -1,
        "the CPUs' wake-up latency held while the node runs [µs] (Linux PM QoS through "
        "/dev/cpu_dma_latency: root or write access to it); 0 keeps idle CPUs polling between "
        "steps (run_scenarios and the launch file ask for it), -1 = leave the system alone",
        (_latency,),
    ),
)


def target_parameters(
    prefix: str, what: str, mass: float, inertia: list[float]
) -> tuple[ParamSpec, ...]:
    """Rows of a grasped body: ``<prefix>.mass``, ``.inertia``, ``.grasp_offset``, "
    "``.grasp_orientation``."""
    return (
        ParamSpec(f"{prefix}.mass", mass, f"{what} mass [kg]", (finite, positive)),
        ParamSpec(
            f"{prefix}.inertia",
            inertia,
            f"{what} principal inertia [kg m^2]",
            (length(3), finite, _positive_each),
            limit=1e8,
        ),
        ParamSpec(
            f"{prefix}.grasp_offset",
            [0.0, 0.0, 0.5],
            f"{what} centre of mass in the ee frame [m]",
            (length(3), finite),
            limit=100.0,
        ),
        ParamSpec(
            f"{prefix}.grasp_orientation",
            [0.0, 0.0, 0.0, 1.0],
            f"{what} principal axes in the ee frame, quaternion (x, y, z, w)",
            (length(4), finite, unit_quaternion),
        ),
    )


#: the robot_description texts of this process, each in a private folder of its own
_DESCRIPTION_FILES: dict[str, str] = {}


def _description_file(text: str) -> str:
    """A file holding ``text`` that no other user can have written: created exclusively,
    mode 0600, in a folder made for it by ``tempfile.mkdtemp`` (mode 0700), removed at exit.
    A name in the shared temporary directory could be planted by another local user."""
    digest = hashlib.sha256(text.encode()).hexdigest()
    if digest not in _DESCRIPTION_FILES:
        folder = tempfile.mkdtemp(prefix="space_robot_impedance-")
        atexit.register(shutil.rmtree, folder, True)
        path = os.path.join(folder, "robot_description.urdf")
        with os.fdopen(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "w") as out:
            out.write(text)
        _DESCRIPTION_FILES[digest] = path
    return _DESCRIPTION_FILES[digest]


def urdf_file(values: dict[str, Any]) -> str:
    """The URDF file ``urdf_path`` names (a package config file, or the chaser by default),
    or a private file holding the ``robot_description`` text. Raises ParameterError when
    both are given."""
    text = values.get("robot_description", "")
    if not text:
        return config_path(values["urdf_path"]) if values["urdf_path"] else default_urdf()
    if values["urdf_path"]:
        raise ParameterError(
            f"parameters 'urdf_path' = {values['urdf_path']!r} and 'robot_description' (a URDF "
            "text) are both set: give one"
        )
    return _description_file(text)


def robot_from_params(values: dict[str, Any]) -> FreeFloatingRobot:
    """The robot of ``urdf_path``, with ``grasp.joint_positions`` checked against it (count
    and URDF position limits)."""
    path = urdf_file(values)
    try:
        robot = FreeFloatingRobot.from_urdf(path, ee_frame=values["ee_frame"])
    except (FileNotFoundError, ValueError) as error:
        source = (
            "'robot_description' (the URDF text)"
            if values.get("robot_description")
            else f"'urdf_path' = {values['urdf_path']!r}"
        )
        raise ParameterError(
            f"parameters {source}, 'ee_frame' = {values['ee_frame']!r}: {error}"
        ) from None
    phi = values["grasp.joint_positions"]
    if len(phi) != robot.n_joints:
        raise ParameterError(
            f"parameter 'grasp.joint_positions' = {phi!r}: "
            f"must have {robot.n_joints} elements (the joints of {path})"
        )
    for name, angle, low, high in zip(
        robot.joint_names, phi, robot.position_lower, robot.position_upper, strict=True
    ):
        if not low <= angle <= high:
            raise ParameterError(
                f"parameter 'grasp.joint_positions' = {phi!r}: joint '{name}' at {angle!r} rad "
                f"is outside its URDF limits [{low:g}, {high:g}]"
            )
    return robot


def grasp_from_params(values: dict[str, Any], rate_error: float = 0.0) -> GraspConditions:
    return GraspConditions(
        tuple(values["grasp.base_position"]),
        tuple(values["grasp.base_orientation"]),
        tuple(values["grasp.joint_positions"]),
        values["grasp.tumble_rate"],
        tuple(values["grasp.tumble_axis"]),
        rate_error,
    )


def target_from_params(values: dict[str, Any], prefix: str) -> TargetParams:
    try:
        return TargetParams(
            values[f"{prefix}.mass"],
            tuple(values[f"{prefix}.inertia"]),
            tuple(values[f"{prefix}.grasp_offset"]),
            tuple(values[f"{prefix}.grasp_orientation"]),
        )
    except ValueError as error:
        raise ParameterError(f"parameters '{prefix}.*': {error}") from None
