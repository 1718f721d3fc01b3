"""The impedance laws, the planner, the estimator and the exact closed-loop relation."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pinocchio as pin
import pytest
from helpers import assert_rel_close, cached_scenario

from space_robot_impedance.core.control import (
    ImpedanceController,
    ImpedanceGains,
    damped_pinv,
    log3,
)
from space_robot_impedance.core.estimation import GraspedInertiaEstimator
from space_robot_impedance.core.model import RobotState
from space_robot_impedance.core.planner import (
    NominalPrediction,
    NominalPredictor,
    StabilizationPlan,
    predict_nominal,
)
from space_robot_impedance.params.controller import CONTROLLER_PARAMETERS
from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.params.schema import ParameterError, validate
from space_robot_impedance.study.loop.closed_loop import wrench_model

TABLE_III = ImpedanceGains([100.0] * 3 + [300.0] * 3, [300.0] * 6, [100.0] * 3 + [500.0] * 3)


@pytest.mark.parametrize(
    "name, values, message",
    [
        ("Lambda_d", [0.0] + [1.0] * 5, "must be > 0"),
        ("K_d", [1.0] * 5 + [-1.0], "must be > 0"),
        ("D_d", [-0.1] + [1.0] * 5, "must be >= 0"),
        ("Lambda_d", [1.0] * 5, "6 elements"),
        ("K_d", [1.0] * 5 + [float("inf")], "finite"),
        ("D_d", [float("nan")] * 6, "finite"),
    ],
)
def test_bad_gains_are_rejected_with_name_and_value(name, values, message):
    gains = {"Lambda_d": [1.0] * 6, "D_d": [1.0] * 6, "K_d": [1.0] * 6, name: values}
    with pytest.raises(ValueError, match=f"{name}.*{message}"):
        ImpedanceGains(**gains)
    with pytest.raises(ParameterError, match=f"'gains.{name}'.*{message}"):
        validate(CONTROLLER_PARAMETERS, {f"gains.{name}": values})


@pytest.mark.parametrize(
    "values, message",
    [
        ({"task_frame": "body"}, "one of"),
        ({"force_feedback": 1}, "wrong type"),
        ({"nullspace_damping": -1.0}, ">= 0"),
        ({"force_feedback_gain": 1.5}, "<= 1.0"),
        ({"gains.K_d": [1, 1, 1, 1, 1, 1]}, "wrong type"),
        ({"gain.K_d": [1.0] * 6}, "unknown parameter 'gain.K_d'"),
    ],
)
def test_controller_parameter_rows_reject_bad_values(values, message):
    with pytest.raises(ParameterError, match=message):
        validate(CONTROLLER_PARAMETERS, values)


@pytest.mark.parametrize(
    "angle",
    [
        0.0,
        1e-9,
        1e-5,
        1e-3,
        0.5,
        2.0,
        3.0,
        np.pi - 0.1416,
        np.pi - 0.1414,
        np.pi - 1e-3,
        np.pi - 1e-7,
    ],
)
def test_log3_is_the_rotation_vector_at_every_angle(angle):
    """The compiled log3 of the pose error gives back the rotation vector of exp3, as
    pin.log3 does, on both sides of its switch to the symmetric part near pi."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        axis = rng.normal(size=3)
        omega = angle * axis / np.linalg.norm(axis)
        R = pin.exp3(omega)
        np.testing.assert_allclose(log3(R), omega, rtol=0, atol=1e-14)
        np.testing.assert_allclose(log3(R), pin.log3(R), rtol=0, atol=1e-13)


def test_damped_pinv_is_exact_above_the_threshold_and_bounded_below():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 7))
    A_pinv, damped, ratio = damped_pinv(A, 1e-3)
    assert not damped
    sv = np.linalg.svd(A, compute_uv=False)
    assert ratio == pytest.approx(sv[-1] / sv[0], rel=1e-12)
    np.testing.assert_allclose(A @ A_pinv, np.eye(6), atol=1e-12)
    U, sigma, Vt = np.linalg.svd(A, full_matrices=False)
    sigma[-1] = 1e-9 * sigma[0]
    singular = (U * sigma) @ Vt
    S_pinv, damped, _ = damped_pinv(singular, 1e-3)
    assert damped and np.linalg.norm(S_pinv, 2) <= 1.0 / (2 * 1e-3 * sigma[0]) * 1.01
    # continuous where the damping switches on
    sigma[-1] = 1e-3 * sigma[0] * (1 + 1e-9)
    above, _, _ = damped_pinv((U * sigma) @ Vt, 1e-3)
    sigma[-1] = 1e-3 * sigma[0] * (1 - 1e-9)
    below, _, _ = damped_pinv((U * sigma) @ Vt, 1e-3)
    assert_rel_close(below, above, 1e-6, "pseudo-inverse across the switch")


def test_plan_is_consistent_and_ends_at_rest():
    rng = np.random.default_rng(1)
    start = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
    plan = StabilizationPlan("base", 10.0, start, rng.normal(size=6) * 0.05)
    ref0, ref_end = plan.reference(0.0), plan.reference(12.0)
    np.testing.assert_allclose(ref0.twist, plan.start_twist)
    np.testing.assert_allclose(ref0.acceleration, 0.0, atol=1e-15)
    np.testing.assert_allclose(ref_end.twist, 0.0, atol=1e-15)
    assert ref_end.pose.isApprox(plan.reference(10.0).pose, 1e-14)
    h = 1e-5
    for t in (0.5, 3.0, 7.7, 9.0):
        before, now, after = plan.reference(t - h), plan.reference(t), plan.reference(t + h)
        assert_rel_close(
            (after.twist - before.twist) / (2 * h), now.acceleration, 1e-6, "twist rate"
        )
        assert_rel_close(
            (after.pose.translation - before.pose.translation) / (2 * h), now.twist[:3], 1e-6, "v"
        )
        omega = pin.log3(after.pose.rotation @ before.pose.rotation.T) / (
            2 * h
        )  # world-frame rate
        assert_rel_close(omega, now.twist[3:], 1e-6, "omega")


@pytest.fixture(scope="module")
def case1():
    return cached_scenario(scenario_files("recommended", "case1"))


def test_predicted_wrench_with_the_true_inertia_is_exact(case1):
    """F_hat0 + W_hat tau, eq (4) with M of the true target, equals the plant's wrench at
    zero torque and its dF/dtau."""
    robot, plant = case1.sim.robot, case1.plant
    controller = ImpedanceController(
        robot,
        case1.controller.settings,
        GraspedInertiaEstimator(case1.sim.target.inertia_in_ee()),
    )
    law = controller.law(plant.state(), case1.plan.reference(0.0))
    F0_hat, W_hat = controller.predicted_wrench(law)
    F0, W = wrench_model(plant)
    assert np.linalg.norm(F0) > 1e-2  # the tumbling target's velocity terms
    assert_rel_close(F0_hat, F0, 1e-9, "wrench at zero torque")
    assert_rel_close(W_hat, W, 1e-9, "dF/dtau")


def test_warm_up_leaves_the_controller_as_it_was():
    """The controller node warms its controller up before its first state (the first step
    loads the compiled kernels): nothing in the controller changes — tare, estimate, filters,
    the predictor's memory, the counters — so the loop run after ``warm_up`` is the loop run
    without it, bit for bit."""
    files = scenario_files("recommended", "case1", "realistic")
    cold, warm = cached_scenario(files), cached_scenario(files)
    before = pickle.dumps(warm.controller)
    state = warm.plant.state()
    moving = RobotState(
        state.base_position,
        state.base_orientation,
        state.base_twist + 0.01,
        state.joint_positions + 0.1,
        state.joint_velocities + 0.05,
    )
    warm.controller.warm_up(moving, warm.plan.reference(1.0))
    assert pickle.dumps(warm.controller) == before
    broken = RobotState(
        state.base_position,
        state.base_orientation,
        state.base_twist,
        state.joint_positions,
        np.full(7, np.nan),
    )
    warm.controller.warm_up(broken, warm.plan.reference(1.0))  # refused: not raised
    assert pickle.dumps(warm.controller) == before
    a, b = cold.run(0.3, record_every=1), warm.run(0.3, record_every=1)
    np.testing.assert_array_equal(a.tau, b.tau)


@pytest.mark.parametrize("task_frame", ["base", "inertial"])
@pytest.mark.parametrize(
    "force_feedback, sensor", [(False, "causal"), (True, "causal"), (True, "ideal")]
)
def test_exact_closed_loop_relation(task_frame, force_feedback, sensor):
    """Lambda_d x~'' + D_d x~' + K_d x~ = Lambda_d G (F_true - F_used), step by step, from
    the plant's true accelerations; with the ideal sensor it is (24): zero."""
    overrides = {
        "task_frame": task_frame,
        "force_feedback": force_feedback,
        "wrench_prediction": False,
        "nullspace_damping": 0.5,
    }
    scenario = cached_scenario(scenario_files("paper", "impact"), overrides)
    result = scenario.run(1.5, sensor, record_every=1)
    usable = ~(result.damped | result.saturated)
    assert usable.sum() > 1000
    r, predicted = result.residual[usable], result.residual_predicted[usable]
    gains = scenario.controller.settings.gains
    scale = np.max(np.abs(gains.K_d * result.x_tilde[usable]))  # the size of the impedance terms
    assert scale > 1e-3
    if sensor == "ideal":
        assert np.max(np.abs(r)) <= 1e-6 * scale
    else:
        assert np.max(np.abs(predicted)) > 1e-3 * scale  # the uncancelled wrench matters
        assert np.max(np.abs(r - predicted)) <= 1e-6 * np.max(np.abs(r))


def test_printed_eq_19_misses_a_term():
    """With G replaced by H_e^-1 (the printed (19)-(20)), the relation fails."""
    scenario = cached_scenario(
        scenario_files("paper", "impact"), {"task_frame": "inertial", "force_feedback": False}
    )
    state = scenario.plant.state()
    law = scenario.controller.law(state, scenario.plan.reference(0.0))
    G_printed = np.linalg.inv(law.inverted.H_e)
    assert np.linalg.norm(law.G - G_printed) > 0.1 * np.linalg.norm(law.G)


def test_nominal_prediction_conserves_momentum_and_follows_the_plan(case1):
    config = case1.controller_config
    nominal = predict_nominal(
        config.robot, config.estimated_target, config.grasp, case1.plan, 5.0, dt=0.01
    )
    assert nominal.time[-1] == pytest.approx(5.0)
    # zero chaser momentum + target spin: the base moves, the wrench is finite and not zero
    assert np.linalg.norm(nominal.base_position[-1] - nominal.base_position[0]) > 1e-3
    assert np.all(np.isfinite(nominal.wrench)) and np.max(np.abs(nominal.wrench)) > 1e-4


def test_the_nominal_prediction_grows_as_asked_and_is_the_whole_one_to_the_bit(case1):
    config = case1.controller_config
    args = (config.robot, config.estimated_target, config.grasp, case1.plan, 3.0, 0.02, 1.0)
    whole = predict_nominal(*args)
    predictor = NominalPredictor(*args)
    first = predictor.until(1.0)
    # the samples up to the first at or after 1 s, none beyond: the rest costs nothing yet
    assert predictor.filled == len(first.time) == 51 and first.time[-1] == pytest.approx(1.0)
    for t in (1.01, 1.37, 2.99, 3.0, 7.0):
        grown = predictor.until(t)
        assert grown.time[-1] >= min(t, 3.0) - 1e-12
    for field in dataclasses.fields(NominalPrediction):
        np.testing.assert_array_equal(getattr(grown, field.name), getattr(whole, field.name))


def test_a_nominal_prediction_that_meets_a_singularity_ends_at_the_sample_before():
    """The 0.1 rad/s tumble's 20 s plan (docs/results.md, the envelope): the arm's dynamics
    are singular after about 6.7 s; the prediction says so once and then ends there."""
    scenario = cached_scenario(
        scenario_files("recommended", "case1"),
        {"grasp.tumble_rate": 0.1, "planner.on_infeasible": "warn"},
        {"grasp.tumble_rate": 0.1},
    )
    config = scenario.controller_config
    predictor = NominalPredictor(
        config.robot, config.estimated_target, config.grasp, scenario.plan, 20.0, 0.02, 1.0
    )
    with pytest.raises(ValueError, match="the integration fails after t = 6.7"):
        predictor.until(20.0)
    ended = predictor.until(20.0)
    assert predictor.failure.startswith("the integration fails after t = 6.7")
    assert "singular dexp" in predictor.failure and "theta" not in predictor.failure
    assert ended.time[-1] == pytest.approx(6.72) and len(ended.wrench) == len(ended.time)
    assert np.all(np.isfinite(ended.joint_positions))
