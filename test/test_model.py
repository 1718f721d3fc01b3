"""URDF loader, serial chain reversal, state validation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import urdf_samples
from helpers import CHASER_URDF, assert_rel_close, random_state

from space_robot_impedance.core.model import (
    FreeFloatingRobot,
    RobotModelError,
    RobotState,
    TargetParams,
)


def test_chaser_matches_table_one(robot):
    assert robot.n_joints == 7
    assert robot.joint_names == [f"joint{i}" for i in range(1, 8)]
    base = robot.model.inertias[1]
    assert base.mass == pytest.approx(140.0)
    np.testing.assert_allclose(base.inertia, np.diag([18.0, 20.0, 22.0]), atol=1e-12)
    for joint_id in range(2, 9):
        link = robot.model.inertias[joint_id]
        assert link.mass == pytest.approx(3.3)
        np.testing.assert_allclose(link.inertia, 0.0056 * np.eye(3), atol=1e-12)
    assert robot.mass == pytest.approx(140.0 + 7 * 3.3)
    assert np.all(robot.effort_limit > 0) and np.all(robot.velocity_limit > 0)
    assert np.all(robot.position_lower < robot.position_upper)


def test_reversing_twice_gives_the_chain_back(robot):
    twice = robot.chain.reversed().reversed()
    assert twice.root_name == robot.chain.root_name and twice.tip_name == robot.chain.tip_name
    assert np.allclose(
        twice.root_inertia.toDynamicParameters(),
        robot.chain.root_inertia.toDynamicParameters(),
        atol=1e-12,
    )
    for a, b in zip(twice.joints, robot.chain.joints, strict=True):
        assert a.name == b.name
        np.testing.assert_allclose(a.axis, b.axis, atol=1e-15)
        assert a.placement.isApprox(b.placement, 1e-12)
        np.testing.assert_allclose(
            a.body_inertia.toDynamicParameters(), b.body_inertia.toDynamicParameters(), atol=1e-12
        )


@pytest.mark.parametrize("urdf", [CHASER_URDF, "skewed"])
def test_inverted_model_reproduces_the_forward_kinematics(urdf, tmp_path):
    """Rooted at the ee's world pose, the inverted model puts the base where the forward one is."""
    path = urdf if urdf == CHASER_URDF else urdf_samples.write(tmp_path, urdf_samples.skewed_arm())
    robot = FreeFloatingRobot.from_urdf(path)
    rng = np.random.default_rng(1)
    for _ in range(20):
        state = random_state(rng, robot.n_joints)
        q_inv, *_ = robot.inverted_configuration(state)
        pin.framesForwardKinematics(robot.inverted_model, robot.inverted_data, q_inv)
        oMb = robot.inverted_data.oMf[robot.base_frame_id]
        np.testing.assert_allclose(oMb.translation, state.base_position, atol=1e-12)
        np.testing.assert_allclose(oMb.rotation, state.R_world_base, atol=1e-12)
        # same total mass and centre of mass from either root
        c_fwd = pin.centerOfMass(robot.model, robot.data, robot.q_forward(state))
        c_inv = pin.centerOfMass(robot.inverted_model, robot.inverted_data, q_inv)
        np.testing.assert_allclose(c_inv, c_fwd, atol=1e-12)


def test_continuous_joint_has_no_position_limits(tmp_path):
    robot = FreeFloatingRobot.from_urdf(urdf_samples.write(tmp_path, urdf_samples.skewed_arm()))
    assert robot.joint_names == ["a", "b", "c", "d", "e", "f"]
    assert np.isinf(robot.position_lower[2]) and np.isinf(robot.position_upper[2])
    np.testing.assert_allclose(robot.chain.joints[0].axis, [0.0, 0.6, 0.8])


@pytest.mark.parametrize(
    "sample, ee_frame, message",
    [
        ("branching", "ee", "not a serial chain"),
        ("zero_mass_link", "ee", "zero mass"),
        ("prismatic", "ee", "not revolute"),
        ("ee_mid_chain", "ee", "not at the tip"),
        ("skewed_arm", "gripper", "no frame 'gripper'"),
    ],
)
def test_loader_rejects_what_is_not_a_floating_serial_chain(tmp_path, sample, ee_frame, message):
    path = urdf_samples.write(tmp_path, getattr(urdf_samples, sample)())
    with pytest.raises(RobotModelError, match=message):
        FreeFloatingRobot.from_urdf(path, ee_frame=ee_frame)


def test_loader_reports_a_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.urdf"):
        FreeFloatingRobot.from_urdf(tmp_path / "nowhere.urdf")


def test_loader_reports_a_malformed_file(tmp_path):
    with pytest.raises(RobotModelError, match="cannot parse"):
        FreeFloatingRobot.from_urdf(urdf_samples.write(tmp_path, "<robot name='x'><link"))


@pytest.mark.parametrize(
    "field, value",
    [
        ("base_position", [0.0, 0.0]),
        ("base_orientation", [0.0, 0.0, 0.0, 0.0]),
        ("base_twist", np.zeros(5)),
        ("joint_velocities", np.zeros(6)),
    ],
)
def test_state_rejects_wrong_shapes(field, value):
    fields = dict(
        base_position=np.zeros(3),
        base_orientation=[0, 0, 0, 1],
        base_twist=np.zeros(6),
        joint_positions=np.zeros(7),
        joint_velocities=np.zeros(7),
    )
    fields[field] = value
    with pytest.raises(ValueError, match=field):
        RobotState(**fields)


def test_a_state_of_fresh_arrays_is_the_constructors_to_the_bit(robot):
    """The hot loops' shortcut (no checks, no copies) gives the constructor's state: the
    quaternion normalized the same way, into an array of its own; a zero one refused."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        fields = dict(
            base_position=rng.normal(size=3),
            base_orientation=rng.normal(size=4) * rng.uniform(0.1, 10.0),
            base_twist=rng.normal(size=6),
            joint_positions=rng.normal(size=7),
            joint_velocities=rng.normal(size=7),
        )
        given = fields["base_orientation"].copy()
        fresh, made = RobotState.of_fresh_arrays(**fields), RobotState(**fields)
        for name, value in vars(made).items():
            assert np.array_equal(getattr(fresh, name), value), name
        assert np.array_equal(fields["base_orientation"], given)  # not normalized in place
    with pytest.raises(ValueError, match="base_orientation"):
        RobotState.of_fresh_arrays(**{**fields, "base_orientation": np.zeros(4)})
    # the plant's state is its own: writing to the plant's arrays does not change it
    q, v = robot.q_forward(made), robot.v_forward(made)
    state = robot.state_from_forward(q, v)
    q[:] = 0.0
    assert np.array_equal(state.joint_positions, made.joint_positions)


@pytest.mark.parametrize(
    "field, value",
    [
        ("mass", 0.0),
        ("mass", float("nan")),
        ("inertia", (1.0, 1.0, 3.0)),
        ("inertia", (1.0, -1.0, 1.0)),
        ("grasp_offset", (0.0, 0.5)),
        ("grasp_orientation", (0.0, 0.0, 0.0, 0.0)),
    ],
)
def test_target_params_validation_names_the_field(field, value):
    fields = dict(mass=140.0, inertia=(18.0, 20.0, 22.0), grasp_offset=(0.0, 0.0, 0.5))
    fields[field] = value
    with pytest.raises(ValueError, match=field):
        TargetParams(**fields)


def test_target_inertia_in_ee_frame():
    """Parallel-axis theorem: 0.5 m offset along z adds m d^2 about x and y."""
    target = TargetParams(mass=140.0, inertia=(18.0, 20.0, 22.0), grasp_offset=(0.0, 0.0, 0.5))
    inertia = target.inertia_in_ee()
    assert inertia.mass == 140.0
    np.testing.assert_allclose(inertia.lever, [0.0, 0.0, 0.5])
    about_ee = inertia.inertia + 140.0 * (0.25 * np.eye(3) - np.outer([0, 0, 0.5], [0, 0, 0.5]))
    np.testing.assert_allclose(np.diag(about_ee), [18.0 + 35.0, 20.0 + 35.0, 22.0])
    rotated = TargetParams(
        mass=1.0,
        inertia=(1.0, 2.0, 2.5),
        grasp_offset=(0.0, 0.0, 0.0),
        grasp_orientation=(0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)),
    )
    assert_rel_close(
        np.diag(rotated.inertia_in_ee().inertia), [2.0, 1.0, 2.5], 1e-12, "rotated axes"
    )
