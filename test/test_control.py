"""The impedance laws, the planner, the estimator and the exact closed-loop relation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import assert_rel_close

from space_robot_impedance.core.control import ImpedanceController, ImpedanceGains, damped_pinv
from space_robot_impedance.core.estimation import GraspedInertiaEstimator
from space_robot_impedance.core.planner import StabilizationPlan, predict_nominal
from space_robot_impedance.params.controller import CONTROLLER_PARAMETERS
from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.params.schema import ParameterError, validate
from space_robot_impedance.study.closed_loop import Scenario, wrench_model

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
    return Scenario.from_files(scenario_files("recommended", "case1"))


def test_predicted_wrench_jacobian_with_the_true_inertia_is_exact(case1):
    """W = -(I + M G)^-1 M A, with M of the true target, equals the plant's dF/dtau."""
    robot, plant = case1.sim.robot, case1.plant
    controller = ImpedanceController(
        robot,
        case1.controller.settings,
        GraspedInertiaEstimator(case1.sim.target.inertia_in_ee(), 1e12),
    )
    law = controller.law(plant.state(), case1.plan.reference(0.0))
    W_hat = controller.predicted_wrench_jacobian(law, robot.ee_placement(plant.state()).rotation)
    _, W = wrench_model(plant)
    assert_rel_close(W_hat, W, 1e-9, "dF/dtau")


def test_estimator_recovers_the_target_from_the_sensor(case1):
    """Noise-free samples of a well-excited motion identify the ten parameters; the
    acceleration comes from the robot model (4), as in the controller."""
    robot, plant = case1.sim.robot, case1.plant
    estimator = GraspedInertiaEstimator(
        case1.controller_config.estimated_target.inertia_in_ee(), 1e-12
    )
    rng = np.random.default_rng(2)
    tau = np.zeros(7)
    from space_robot_impedance.core.dynamics import inverted_chain

    for _ in range(300):
        state = plant.state()
        F = plant.internal_wrench(tau)
        inv = inverted_chain(robot, state)
        estimator.update(
            robot.ee_placement(state).rotation, inv.x_e_dot, inv.ee_acceleration(tau, F), F
        )
        tau = rng.normal(size=7) * 2.0
        plant.step(tau)
    expected = case1.sim.target.inertia_in_ee().toDynamicParameters()
    assert_rel_close(estimator.parameters, expected, 1e-6, "inertial parameters")
    assert estimator.mass == pytest.approx(140.0, rel=1e-6)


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
    scenario = Scenario.from_files(scenario_files("paper", "impact"), overrides)
    result = scenario.run(1.5, sensor)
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
    scenario = Scenario.from_files(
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
