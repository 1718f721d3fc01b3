"""Each node's per-period rules as plain classes (``session/``), in milliseconds: the rules
the controller node, the simulator node and the in-process loop share."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from helpers import cached_scenario

from space_robot_impedance.core.sensor import SensorModel
from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.session.controller import ControllerSession
from space_robot_impedance.session.simulator import SimulatorSession
from space_robot_impedance.study.loop.closed_loop import Scenario

PERIOD = 1e-3
CONTACT = 0.005  # five pre-contact periods
PERIOD_NS = 1_000_000


@pytest.fixture(scope="module")
def built() -> Scenario:
    return cached_scenario(scenario_files("recommended", "case1", "realistic"))


@pytest.fixture
def scenario(built) -> Scenario:
    return copy.deepcopy(built)


def _session(scenario: Scenario, **kwargs) -> tuple[ControllerSession, list]:
    events: list = []
    kwargs.setdefault("telemetry_period", 0.01)
    session = ControllerSession(
        scenario.controller,
        scenario.plan,
        CONTACT,
        PERIOD,
        on_event=lambda level, message: events.append((level, message)),
        **kwargs,
    )
    return session, events


def test_the_pre_contact_phase_tares_and_commands_nothing(scenario):
    session, events = _session(scenario)
    state = scenario.plant.state()
    rng = np.random.default_rng(3)
    readings = rng.normal(size=(5, 6))
    for k, reading in enumerate(readings):
        step = session.step(k * PERIOD_NS, state, reading, np.zeros(7))
        assert step.pre_contact and not step.tau.any()
        assert step.t == pytest.approx((k - 5) * PERIOD, abs=1e-15)
    np.testing.assert_allclose(scenario.controller.tare.offset, readings.mean(axis=0), atol=1e-15)
    assert scenario.controller.tare.samples == 5
    contact = session.step(5 * PERIOD_NS, state, readings[0], np.zeros(7))
    assert not contact.pre_contact and contact.t == 0.0
    assert np.abs(contact.tau).max() > 0
    assert contact.reference.twist == pytest.approx(scenario.plan.reference(0.0).twist)
    assert scenario.controller.tare.samples == 5  # contact readings no longer tare
    assert not events


def test_a_first_state_past_the_contact_runs_untared_and_says_so(scenario):
    session, events = _session(scenario)
    step = session.step(8 * PERIOD_NS, scenario.plant.state(), np.ones(6), np.zeros(7))
    assert step.t == pytest.approx(3 * PERIOD)
    assert scenario.controller.tare.samples == 0
    assert [level for level, _ in events] == ["warning"] and "untared" in events[0][1]


def test_origin_at_the_first_state_for_a_stack_on_its_own_clock(scenario):
    session, _ = _session(scenario, origin_at_first_state=True)
    start = 1_700_000_000 * 10**9
    state = scenario.plant.state()
    assert session.step(start, state, np.zeros(6), np.zeros(7)).pre_contact
    contact = session.step(start + 5 * PERIOD_NS, state, np.zeros(6), np.zeros(7))
    assert contact.t == 0.0 and not contact.pre_contact


def test_a_stamp_back_in_time_restarts_plan_tare_and_estimate(scenario):
    session, events = _session(scenario)
    state = scenario.plant.state()
    for k in range(5):
        session.step(k * PERIOD_NS, state, np.full(6, 2.0), np.zeros(7))
    for k in range(5, 30):
        session.step(k * PERIOD_NS, state, np.full(6, 2.0), session.tau_prev)
    assert scenario.controller.tare.samples == 5
    again = session.step(0, state, np.full(6, 4.0), session.tau_prev)
    assert again.pre_contact and not session.tau_prev.any()
    assert scenario.controller.tare.samples == 1
    np.testing.assert_array_equal(scenario.controller.tare.offset, np.full(6, 4.0))
    assert any("went back" in message for _, message in events)


def test_a_tare_on_request_averages_the_next_readings_then_replaces_the_zero(scenario):
    session, events = _session(scenario)
    state = scenario.plant.state()
    for k in range(6):
        session.step(k * PERIOD_NS, state, np.zeros(6), session.tau_prev)
    session.request_tare(samples=3)
    offsets = [np.full(6, value) for value in (1.0, 2.0, 6.0)]
    for k, reading in enumerate(offsets):
        session.step((6 + k) * PERIOD_NS, state, reading, session.tau_prev)
        if k < 2:
            assert scenario.controller.tare.offset[0] == 0.0
    np.testing.assert_allclose(scenario.controller.tare.offset, np.full(6, 3.0))
    assert any(message.startswith("tared") for _, message in events)


def test_the_held_torque_is_the_effort_only_when_it_is_plausible(scenario):
    session, _ = _session(scenario)
    session.tau_prev = np.full(7, 0.25)
    limit = scenario.controller.robot.effort_limit
    good = 1.5 * limit
    tau, plausible = session.held_torque(good)
    assert plausible and tau is good
    for bad in (np.full(7, np.nan), 2.5 * limit):
        tau, plausible = session.held_torque(bad)
        assert not plausible and tau is session.tau_prev
    tau, plausible = session.held_torque(None)
    assert plausible and tau is session.tau_prev


def test_a_failed_step_leaves_the_session_as_it_was(scenario):
    session, _ = _session(scenario)
    state = scenario.plant.state()
    for k in range(6):
        session.step(k * PERIOD_NS, state, np.zeros(6), session.tau_prev)
    before = session.tau_prev.copy()
    with pytest.raises(ValueError):
        session.step(6 * PERIOD_NS, state, np.full(6, np.nan), before)
    np.testing.assert_array_equal(session.tau_prev, before)
    session.step(6 * PERIOD_NS, state, np.zeros(6), before)  # the same stamp works after it


def test_the_telemetry_schedule(scenario):
    lockstep, _ = _session(scenario)
    assert [lockstep.telemetry_due(k * PERIOD_NS) for k in range(0, 25, 5)] == [
        True,
        False,
        True,
        False,
        True,
    ]
    latest, _ = _session(scenario, origin_at_first_state=True)
    start = 123_456_789
    due = [latest.telemetry_due(start + k * 3 * PERIOD_NS) for k in range(8)]
    assert due == [True, False, False, False, True, False, False, False]
    every, _ = _session(scenario, telemetry_period=0.0)
    assert all(every.telemetry_due(k) for k in (1, 7, 13))


def _sensor() -> SensorModel:
    return SensorModel(
        force_noise_std=0.1,
        torque_noise_std=0.005,
        wrench_bias=(0.5, -0.2, 0.1, 0.01, 0.0, -0.02),
        joint_position_noise_std=1e-4,
        joint_velocity_noise_std=1e-3,
        seed=7,
    )


def test_the_simulator_holds_the_plant_through_the_pre_contact_phase(scenario):
    plant = scenario.plant
    start = plant.q.copy()
    simulator = SimulatorSession(plant, PERIOD, CONTACT, _sensor())
    tau = np.full(7, 0.5)
    for _ in range(5):
        reading, fresh = simulator.measure()
        assert fresh and not simulator.in_contact
        simulator.advance(tau)
    np.testing.assert_array_equal(plant.q, start)
    assert simulator.in_contact and simulator.sim_ns == 5 * PERIOD_NS
    simulator.advance(tau)
    assert np.abs(plant.q - start).max() > 0


def test_the_sensors_are_read_once_per_step_encoders_navigation_wrist(scenario):
    plant = scenario.plant
    simulator = SimulatorSession(plant, PERIOD, CONTACT, _sensor())
    twin = _sensor()
    tau = np.full(7, 0.5)
    for step in range(8):
        reading, fresh = simulator.measure()
        again, fresh_again = simulator.measure()
        assert fresh and not fresh_again and again is reading
        state = plant.state()
        positions, velocities = twin.joints(state.joint_positions, state.joint_velocities)
        base = twin.base(state.base_position, state.base_orientation, state.base_twist)
        true = plant.internal_wrench(simulator.held_tau, frame="ee") if step >= 5 else np.zeros(6)
        np.testing.assert_array_equal(reading.measured.joint_positions, positions)
        np.testing.assert_array_equal(reading.measured.joint_velocities, velocities)
        for measured, expected in zip(reading.base, base, strict=True):
            np.testing.assert_array_equal(measured, expected)
        np.testing.assert_array_equal(reading.wrench, twin.wrench(true, PERIOD))
        simulator.advance(tau)


def test_a_reset_gives_the_same_run_again(scenario):
    simulator = SimulatorSession(scenario.plant, PERIOD, CONTACT, _sensor())

    def run() -> list[np.ndarray]:
        out = []
        for _ in range(8):
            reading, _ = simulator.measure()
            out.append(np.concatenate([reading.wrench, reading.measured.joint_positions]))
            simulator.advance(np.full(7, 0.3))
        return out

    first = run()
    simulator.reset()
    assert simulator.step_index == 0 and not simulator.held_tau.any()
    np.testing.assert_array_equal(run(), first)


def test_a_period_that_is_no_multiple_of_the_plant_step_is_refused(scenario):
    with pytest.raises(ValueError, match="control_period"):
        SimulatorSession(scenario.plant, scenario.plant.dt * 2.5)


def _navigation() -> SensorModel:
    return SensorModel(
        base_attitude_noise_std=1e-4,
        base_rate_noise_std=1e-5,
        base_rate_bias=(1e-5, -1e-5, 5e-6),
        base_position_noise_std=1e-3,
        base_velocity_noise_std=2e-3,
        seed=4,
    )


def test_the_navigation_errors_have_the_statistics_of_their_parameters():
    """Attitude noise as a rotation in base axes, gyro noise and bias in base axes, position
    and velocity noise in world: each error's sample mean and standard deviation, over 4000
    periods at a tilted, moving base, are the parameters' (to 10 %, the mean to 4 sigma)."""
    import pinocchio as pin

    from space_robot_impedance.core.frames import twist_from_child

    sensor, n = _navigation(), 4000
    orientation = pin.Quaternion(pin.exp3(np.array([0.3, -0.5, 1.1]))).coeffs()
    R = pin.Quaternion(orientation).toRotationMatrix()
    position, twist = np.array([1.0, 2.0, -0.5]), np.array([0.01, -0.02, 0.03, 0.05, 0.0, -0.04])
    errors = []
    for _ in range(n):
        p, q, child = sensor.base(position, orientation, twist)
        measured = twist_from_child(q, child)
        attitude = pin.log3(R.T @ pin.Quaternion(q).toRotationMatrix())
        errors.append(
            np.r_[
                attitude, R.T @ (measured[3:] - twist[3:]), p - position, measured[:3] - twist[:3]
            ]
        )
    errors = np.array(errors)
    expected_std = np.repeat([1e-4, 1e-5, 1e-3, 2e-3], 3)
    expected_mean = np.r_[np.zeros(3), 1e-5, -1e-5, 5e-6, np.zeros(6)]
    np.testing.assert_allclose(errors.std(axis=0), expected_std, rtol=0.1)
    assert np.all(np.abs(errors.mean(axis=0) - expected_mean) < 4 * expected_std / np.sqrt(n))


def test_exact_navigation_is_the_state_and_a_dead_wrist_reads_its_bias():
    """Without navigation errors the base reads as it is (the twist through the odometry's
    base axes and back, to round-off); a dead wrist reads its bias whatever the load, and
    draws its noise all the same, so that every other reading equals a live sensor's."""
    from space_robot_impedance.core.frames import twist_from_child

    live = SensorModel(
        force_noise_std=0.1,
        joint_velocity_noise_std=1e-3,
        wrench_bias=(1, 2, 3, 0.1, 0.2, 0.3),
        seed=2,
    )
    dead = SensorModel(
        force_noise_std=0.1,
        joint_velocity_noise_std=1e-3,
        wrench_bias=(1, 2, 3, 0.1, 0.2, 0.3),
        dead=True,
        seed=2,
    )
    assert not dead.ideal
    orientation = np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9])
    twist = np.array([0.01, -0.02, 0.03, 0.05, 0.0, -0.04])
    for _ in range(5):
        for sensor in (live, dead):
            p, q, child = sensor.base(np.zeros(3), orientation, twist)
            assert q is orientation
            np.testing.assert_allclose(twist_from_child(q, child), twist, rtol=0, atol=1e-17)
        np.testing.assert_array_equal(
            live.joints(np.zeros(7), np.ones(7)), dead.joints(np.zeros(7), np.ones(7))
        )
        load = np.array([40.0, -20.0, 10.0, 2.0, -1.0, 0.5])
        assert np.array_equal(dead.wrench(load, PERIOD), [1, 2, 3, 0.1, 0.2, 0.3])
        assert np.abs(live.wrench(load, PERIOD) - load).max() > 0.5
