"""The plant: conservation laws, analytic rigid-body motion, the internal wrench, the
initial condition and the integrator's order."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import assert_rel_close, cached_scenario

from sim_node import FreeFloatingPlant, SensorModel
from space_robot_impedance.core.dynamics import forward_chain, inverted_chain
from space_robot_impedance.core.grasp import GraspConditions, contact_state
from space_robot_impedance.core.integration import rkmk4_step
from space_robot_impedance.core.model import TargetParams
from space_robot_impedance.core.plant import JointLimits

TARGET = TargetParams(mass=140.0, inertia=(18.0, 20.0, 22.0), grasp_offset=(0.0, 0.0, 0.5))
GRASP = GraspConditions(
    base_position=(0.1, -0.2, 0.3),
    base_orientation=(0.0, 0.0, 0.0, 1.0),
    joint_positions=(0.2, 0.5, 0.3, 1.5, -0.3, -0.5, 0.1),
    tumble_rate=0.05,
    tumble_axis=(0.0, 0.6, 0.8),
)


@pytest.fixture
def plant(robot):
    plant = FreeFloatingPlant(robot, TARGET, dt=1e-3)
    plant.set_state(contact_state(robot, TARGET, GRASP))
    return plant


def _tracking_torque(plant, phi_ref, t):
    """A bounded joint-space PD torque towards a wandering reference (|tau| <= 5 N m)."""
    ref = phi_ref + 0.3 * np.sin(0.5 * t + np.arange(len(phi_ref)))
    return np.clip(-20.0 * (plant.q[7:] - ref) - 10.0 * plant.v[6:], -5.0, 5.0)


def test_momentum_is_conserved_over_60_s(plant):
    h0 = plant.momentum()
    assert np.linalg.norm(h0[3:]) > 0.5  # the tumbling target carries angular momentum
    phi_ref = plant.q[7:].copy()
    worst = 0.0
    for k in range(60_000):
        plant.step(_tracking_torque(plant, phi_ref, k * plant.dt))
        if k % 1000 == 999:
            worst = max(worst, np.linalg.norm(plant.momentum() - h0) / np.linalg.norm(h0))
    assert plant.time == pytest.approx(60.0)
    assert worst <= 1e-9, f"relative momentum drift {worst:.2e}"


def _single_body(inertia: np.ndarray) -> tuple[pin.Model, pin.Data]:
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "body")
    model.appendBodyToJoint(
        joint, pin.Inertia(5.0, np.zeros(3), np.diag(inertia)), pin.SE3.Identity()
    )
    return model, model.createData()


def test_torque_free_symmetric_body_follows_eulers_closed_form():
    """I1 = I2: omega_3 stays, (omega_1, omega_2) turns at lambda = (I3 - I1) / I1 omega_3
    (omega_1_dot = -lambda omega_2, omega_2_dot = lambda omega_1),
    the centre of mass moves uniformly."""
    I1, I3 = 2.0, 3.0
    model, data = _single_body(np.array([I1, I1, I3]))
    w0 = np.array([0.3, -0.1, 0.8])
    v_com = np.array([0.2, 0.0, -0.1])
    q = pin.neutral(model)
    v = np.r_[v_com, w0]
    h, steps = 1e-3, 10_000
    for _ in range(steps):
        q, v = rkmk4_step(model, q, v, lambda q, v, _: pin.aba(model, data, q, v, np.zeros(6)), h)
    t = h * steps
    lam = (I3 - I1) / I1 * w0[2]
    c, s = np.cos(lam * t), np.sin(lam * t)
    w_expected = np.array([c * w0[0] - s * w0[1], s * w0[0] + c * w0[1], w0[2]])
    assert_rel_close(v[3:], w_expected, 1e-10, "body angular velocity")
    R = pin.Quaternion(q[3:7]).toRotationMatrix()
    assert_rel_close(R @ v[:3], v_com, 1e-10, "centre-of-mass velocity")
    assert_rel_close(q[:3], v_com * t, 1e-10, "centre-of-mass position")
    # the world angular momentum is constant
    assert_rel_close(
        R @ (np.diag([I1, I1, I3]) @ v[3:]), np.diag([I1, I1, I3]) @ w0, 1e-10, "L_world"
    )


def test_torque_free_asymmetric_body_conserves_energy_and_momentum():
    inertia = np.array([1.0, 2.0, 3.0])
    model, data = _single_body(inertia)
    q, v = pin.neutral(model), np.r_[0.0, 0.0, 0.0, 0.1, 1.5, 0.05]  # near the unstable axis
    energy0, L0 = 0.5 * v[3:] @ (inertia * v[3:]), inertia * v[3:]
    for _ in range(20_000):
        q, v = rkmk4_step(
            model, q, v, lambda q, v, _: pin.aba(model, data, q, v, np.zeros(6)), 1e-3
        )
    R = pin.Quaternion(q[3:7]).toRotationMatrix()
    assert abs(0.5 * v[3:] @ (inertia * v[3:]) - energy0) <= 1e-9 * energy0
    assert_rel_close(R @ (inertia * v[3:]), L0, 1e-9, "world angular momentum")
    assert abs(v[4]) < 1.4  # it did flip away from the intermediate axis: a real test of tumbling


def _target_momentum(plant):
    """(P, L about the target's centre of mass) in world, from the target frame's twist."""
    pose, twist = plant.target_pose_twist()
    inertia_world = pose.rotation @ np.diag(TARGET.inertia) @ pose.rotation.T
    return np.r_[TARGET.mass * twist[:3], inertia_world @ twist[3:]], pose.translation


def test_internal_wrench_is_the_targets_rate_of_momentum_change(robot):
    rng = np.random.default_rng(7)
    for _ in range(5):
        plant = FreeFloatingPlant(robot, TARGET, dt=1e-5)
        state = contact_state(robot, TARGET, GRASP)
        state.joint_velocities += 0.2 * rng.normal(size=7)
        plant.set_state(state)
        tau = rng.normal(size=7) * 5
        F_e = plant.internal_wrench(tau)
        p_e = plant.ee_pose().translation
        h_minus, h_plus = [], []
        for sign, store in ((-1.0, h_minus), (1.0, h_plus)):
            plant.set_state(state)
            plant.dt = sign * 1e-5
            plant.step(tau)
            store.append(_target_momentum(plant))
        (hm, cm), (hp, cp) = h_minus[0], h_plus[0]
        rate = (hp - hm) / 2e-5
        com = 0.5 * (cm + cp)
        on_target = -F_e
        torque_about_com = on_target[3:] + np.cross(p_e - com, on_target[:3])
        assert_rel_close(
            np.r_[on_target[:3], torque_about_com], rate, 1e-6, "wrench vs momentum rate"
        )


def test_robot_dynamics_with_the_wrench_reproduce_the_compound(plant, robot):
    """The chaser alone, pushed by the plant's internal wrench, accelerates like the compound:
    the controller's model (inverted chain) and the plant agree."""
    rng = np.random.default_rng(8)
    for _ in range(5):
        tau = rng.normal(size=7) * 5
        base_rate, phi_ddot = plant.accelerations(tau)
        F_e = plant.internal_wrench(tau)
        inv = inverted_chain(robot, plant.state())
        assert_rel_close(inv.joint_acceleration(tau, F_e), phi_ddot, 1e-9, "phi_ddot")
        fwd = forward_chain(robot, plant.state())
        base_expected = np.linalg.solve(fwd.H_b, fwd.J_b.T @ F_e - fwd.c_b - fwd.H_bm @ phi_ddot)
        assert_rel_close(base_rate, base_expected, 1e-9, "base twist rate")


def test_wrench_in_ee_axes_is_the_world_wrench_rotated(plant):
    tau = np.arange(7.0)
    R = plant.ee_pose().rotation
    world, ee = plant.internal_wrench(tau), plant.internal_wrench(tau, frame="ee")
    assert_rel_close(np.r_[R @ ee[:3], R @ ee[3:]], world, 1e-12, "ee vs world axes")
    with pytest.raises(ValueError, match="frame"):
        plant.internal_wrench(tau, frame="base")


@pytest.mark.parametrize("rate_error", [0.0, 0.05])
def test_contact_state_meets_its_constraints(robot, rate_error):
    grasp = GraspConditions(**{**GRASP.__dict__, "tumble_rate_error": rate_error})
    state = contact_state(robot, TARGET, grasp)
    chaser_momentum = forward_chain(robot, state).momentum_about_base
    assert np.linalg.norm(chaser_momentum) < 1e-12
    plant = FreeFloatingPlant(robot, TARGET)
    plant.set_state(state)
    _, twist = plant.target_pose_twist()
    axis = np.array(GRASP.tumble_axis) / np.linalg.norm(GRASP.tumble_axis)
    np.testing.assert_allclose(twist[:3], 0.0, atol=1e-12)  # centre of mass at rest
    np.testing.assert_allclose(twist[3:], (0.05 + rate_error) * axis, atol=1e-12)
    # the momentum of the compound is the target's alone
    inertia_world = plant.ee_pose().rotation @ np.diag(TARGET.inertia) @ plant.ee_pose().rotation.T
    com = plant.target_pose_twist()[0].translation
    np.testing.assert_allclose(
        plant.momentum(),
        np.r_[np.zeros(3), inertia_world @ twist[3:] + np.cross(com, np.zeros(3))],
        atol=1e-12,
    )


def test_integration_error_is_fourth_order(robot):
    def final_state(dt):
        # the order of RK4 on smooth dynamics: the joint drive's speed limit is not smooth
        plant = FreeFloatingPlant(robot, TARGET, dt=dt, limits=JointLimits(enabled=False))
        plant.set_state(contact_state(robot, TARGET, GRASP))
        hold = 4e-3  # the same piecewise-constant torque for every step size
        for k in range(int(round(2.0 / dt))):
            t_held = np.floor(k * dt / hold + 1e-9) * hold
            plant.step(3.0 * np.sin(2.0 * t_held + np.arange(7)))
        return np.r_[plant.q[7:], plant.v]

    reference = final_state(2.5e-4)
    errors = [np.linalg.norm(final_state(dt) - reference) for dt in (4e-3, 2e-3, 1e-3)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(10.0 < ratio < 20.0 for ratio in ratios), (errors, ratios)


def test_sensor_model_is_off_by_default_and_reproducible():
    wrench = np.arange(6.0)
    assert np.array_equal(SensorModel().wrench(wrench), wrench)
    noisy = [SensorModel(force_noise_std=0.1, torque_noise_std=0.01, seed=3) for _ in range(2)]
    first, second = (model.wrench(wrench) for model in noisy)
    assert np.array_equal(first, second) and not np.array_equal(first, wrench)
    with pytest.raises(ValueError, match="force_noise_std"):
        SensorModel(force_noise_std=-1.0)


def test_a_joint_driven_into_its_limit_stops_there_with_momentum_conserved(robot):
    """The end stop is an internal joint torque: the joint stops within a few hundredths of
    a radian of its URDF limit, and the compound's momentum is unchanged to 1e-9."""
    upper = robot.position_upper[6]
    near = GraspConditions(
        GRASP.base_position,
        GRASP.base_orientation,
        (*GRASP.joint_positions[:6], upper - 0.05),
        GRASP.tumble_rate,
        GRASP.tumble_axis,
    )
    plant = FreeFloatingPlant(robot, TARGET, dt=1e-3)
    plant.set_state(contact_state(robot, TARGET, near))
    h0 = plant.momentum()
    tau = np.zeros(7)
    tau[6] = 5.0  # towards the upper limit, held
    for _ in range(1500):
        plant.step(tau)
    phi = plant.q[7 + 6]
    assert upper < phi < upper + 0.05, (phi, upper)
    assert abs(plant.v[6 + 6]) < 0.05  # it came to rest on the stop
    assert plant.stop_contacts > 0
    np.testing.assert_allclose(plant.momentum(), h0, rtol=0, atol=1e-9 * np.linalg.norm(h0))


def test_the_drive_holds_a_joint_at_its_speed_limit(robot, plant):
    tau = np.zeros(7)
    tau[2] = 30.0
    rates = []
    for _ in range(1500):
        plant.step(tau)
        rates.append(abs(plant.v[6 + 2]))
    limit = robot.velocity_limit[2]
    assert max(rates) < 1.1 * limit and rates[-1] > 0.9 * limit, (max(rates), rates[-1], limit)


def test_the_sensor_model_error_terms():
    true = np.array([10.0, -5.0, 2.0, 0.3, -0.2, 0.1])
    delayed = SensorModel(delay_periods=2)
    readings = [delayed.wrench(true * k, 1e-3) for k in range(1, 5)]
    np.testing.assert_array_equal(readings[2], true * 1)  # two periods late
    np.testing.assert_array_equal(readings[3], true * 2)
    filtered = SensorModel(bandwidth=10.0)
    filtered.wrench(np.zeros(6), 1e-3)
    step = [filtered.wrench(true, 1e-3) for _ in range(16)]  # 16 ms = one time constant
    np.testing.assert_allclose(
        step[-1], true * (1 - np.exp(-2 * np.pi * 10.0 * 0.016)), rtol=1e-12
    )
    coarse = SensorModel(
        force_resolution=0.5, torque_resolution=0.25, force_range=6.0, torque_range=0.2
    )
    np.testing.assert_array_equal(coarse.wrench(true), [6.0, -5.0, 2.0, 0.2, -0.2, 0.0])
    # halves of a step round to even (numpy's rule); a NaN stays NaN through the range
    halves = coarse.wrench(np.array([0.25, 0.75, np.nan, 0.125, -0.375, -np.inf]))
    np.testing.assert_array_equal(halves, [0.0, 1.0, np.nan, 0.0, -0.2, -0.2])
    drifting = SensorModel(force_drift_std=0.1, torque_drift_std=0.01, seed=4)
    walk = np.array([drifting.wrench(np.zeros(6), 1e-3) for _ in range(20000)])
    # a random walk: the spread grows like sqrt(t) (20 s: 0.1 * sqrt(20) = 0.45 N)
    assert 0.1 < np.std(walk[-1000:, 0] - walk[:1000, 0].mean()) + abs(walk[-1, 0]) < 2.0
    encoders = SensorModel(joint_position_resolution=0.01)
    positions, _ = encoders.joints(np.array([0.123, -0.456]), np.zeros(2))
    np.testing.assert_allclose(positions, [0.12, -0.46])
    assert SensorModel().ideal and not SensorModel(delay_periods=1).ideal


def test_the_sensor_memory_carries_a_run_on():
    """The stability report sets the sensor's state from a vector: a model given another's
    memory reads what that one would have read, sample for sample."""
    wrenches = [np.arange(6.0) * k for k in range(1, 9)]
    for model in (SensorModel(bandwidth=50.0, delay_periods=3), SensorModel(delay_periods=1)):
        reference = SensorModel(bandwidth=model.bandwidth, delay_periods=model.delay_periods)
        for w in wrenches[:2]:  # the line not yet full: the memory pads with its oldest
            reference.wrench(w, 1e-3)
        model.wrench(np.full(6, 99.0), 1e-3)
        model.set_memory(reference.memory)
        assert model.memory.size == 6 * model.delay_periods + 6 * (model.bandwidth > 0)
        for w in wrenches[2:]:
            np.testing.assert_array_equal(model.wrench(w, 1e-3), reference.wrench(w, 1e-3))
    assert SensorModel().memory.size == 0


def test_the_in_process_runner_reads_the_sensor_model():
    """A runner that accepted sensor.* and ignored it would pass unseen: torques must depend
    on it, and repeat for the same seed."""
    from space_robot_impedance.params.scenarios import scenario_files

    runs = {}
    for sensor in ("ideal", "realistic", "realistic again"):
        scenario = cached_scenario(scenario_files("recommended", "case1", sensor.split()[0]))
        runs[sensor] = scenario.run(0.05).tau
    assert not np.array_equal(runs["ideal"], runs["realistic"])
    np.testing.assert_array_equal(runs["realistic"], runs["realistic again"])


def test_the_momentum_is_the_sum_of_the_bodies_about_the_world_origin(plant):
    """plant.momentum() (the centroidal momentum moved to the origin, L_O = L_c + c x P) is the
    sum over the bodies of Y_i v_i, each moved to world axes about the origin by Pinocchio's
    spatial algebra, at a state whose centre of mass moves and lies off the origin (where a
    wrong c x P shows: conservation alone cannot, as c x P is conserved too)."""
    rng = np.random.default_rng(7)
    plant.q[:3] += [1.5, -0.7, 2.0]
    plant.v = rng.normal(0.0, 0.3, plant.model.nv)
    model, data = plant.model, plant.data
    pin.forwardKinematics(model, data, plant.q, plant.v)
    total = pin.Force.Zero()
    for joint in range(1, model.njoints):
        total += data.oMi[joint].act(model.inertias[joint] * data.v[joint])
    h = plant.momentum()
    assert (
        np.linalg.norm(h[:3]) > 1.0
        and np.linalg.norm(pin.centerOfMass(model, data, plant.q)) > 1.0
    )
    assert_rel_close(h, total.vector, 1e-12, "momentum about the world origin")
