"""The identification of the grasped body (core/estimation.py): the relations it rests on,
checked against Pinocchio, and what it identifies from exact and from bad data."""

import copy
import dataclasses
import itertools
import threading

import numpy as np
import pinocchio as pin
import pytest
from helpers import assert_rel_close, cached_scenario

from space_robot_impedance import scenario_files
from space_robot_impedance.core.dynamics import inverted_chain
from space_robot_impedance.core.estimation import GraspedInertiaEstimator, momentum_regressor
from space_robot_impedance.core.model import RobotState, TargetParams
from space_robot_impedance.core.plant import FreeFloatingPlant
from space_robot_impedance.study.loop.closed_loop import configs_from_files


@pytest.fixture(scope="module")
def case1():
    return cached_scenario(scenario_files("recommended", "case1"))


def test_the_momentum_regressor_is_pinocchios():
    """Y_h(v) pi is the body's momentum I v, and Y_h is bodyRegressor at zero velocity."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = rng.normal(size=6)
        body = pin.Inertia.Random()
        expected = pin.bodyRegressor(pin.Motion.Zero(), pin.Motion(v))
        assert np.array_equal(momentum_regressor(v), expected)
        assert_rel_close(
            momentum_regressor(v) @ body.toDynamicParameters(), body.matrix() @ v, 1e-14
        )


def _random_state(robot, rng) -> RobotState:
    return RobotState(
        base_position=rng.normal(size=3),
        base_orientation=pin.Quaternion(pin.SE3.Random().rotation).coeffs(),
        base_twist=rng.normal(scale=0.3, size=6),
        joint_positions=rng.uniform(robot.position_lower, robot.position_upper),
        joint_velocities=rng.normal(scale=0.3, size=robot.n_joints),
    )


def test_the_momentum_relation_holds_on_random_states(case1):
    """z = C(p) h0 - X Y_h(v) pi: the chaser's momentum about the ee origin (eq 7, control
    model: no target) plus the target's equals the compound's total momentum (Pinocchio's
    centroidal momentum, taken about the ee origin), to 1e-10, on random states and bodies."""
    robot = case1.sim.robot
    rng = np.random.default_rng(1)
    for _ in range(10):
        target = TargetParams(
            mass=rng.uniform(1, 3000),
            inertia=tuple(rng.uniform(100, 150, 3)),
            grasp_offset=tuple(rng.uniform(-1.5, 1.5, 3)),
            grasp_orientation=tuple(pin.Quaternion(pin.SE3.Random().rotation).coeffs()),
        )
        plant = FreeFloatingPlant(robot, target)
        state = _random_state(robot, rng)
        plant.set_state(state)
        inv = inverted_chain(robot, state)
        R, p = inv.R_world_ee, inv.ee_placement[:3, 3]
        twist_ee = np.r_[R.T @ inv.x_e_dot[:3], R.T @ inv.x_e_dot[3:]]
        h_target = momentum_regressor(twist_ee) @ target.inertia_in_ee().toDynamicParameters()
        total = plant.momentum()
        about_ee = np.r_[total[:3], total[3:] - np.cross(p, total[:3])]
        assert_rel_close(inv.momentum + np.r_[R @ h_target[:3], R @ h_target[3:]], about_ee, 1e-10)


def _measured(state: RobotState, rng, velocity_noise_std: float) -> RobotState:
    """The state with white noise on the joint rates [rad/s] and the base's velocity [m/s]
    (the realistic profile's encoders and relative navigation), and a gyro's 1e-5 rad/s."""
    if velocity_noise_std == 0.0:
        return state
    std = np.r_[np.full(3, velocity_noise_std), np.full(3, 1e-5)]
    return dataclasses.replace(
        state,
        base_twist=state.base_twist + std * rng.normal(size=6),
        joint_velocities=state.joint_velocities
        + velocity_noise_std * rng.normal(size=len(state.joint_velocities)),
    )


def _periods(case, target, seconds, noise_std=0.0, dead=False, seed=3, velocity_noise_std=0.0):
    """Smooth torques on a plant with ``target``, one period at a time: the arguments of
    the estimator's ``update``, what the controller has (the chaser's inverted chain at the
    measured state, the reading under the torque held over the period that ended at this
    state)."""
    robot = case.sim.robot
    plant = FreeFloatingPlant(robot, target)
    plant.set_state(case.plant.state())
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0, 2 * np.pi, 7)
    held = np.zeros(7)
    for k in range(int(round(seconds / plant.dt))):
        inv = inverted_chain(robot, _measured(plant.state(), rng, velocity_noise_std))
        reading = np.zeros(6) if dead else plant.internal_wrench(held, frame="ee")
        reading = reading + noise_std * rng.normal(size=6)
        p = inv.ee_placement[:3, 3]
        yield inv.R_world_ee, inv.x_e_dot, inv.phi_dot, inv.H_e, inv.H_em, p, reading, plant.dt
        held = 3.0 * np.sin(2 * np.pi * 0.7 * k * plant.dt + phases)
        plant.step(held)


def _run(case, target, estimator, seconds, **kwargs):
    """:func:`_periods` into ``estimator``, which stays physical at every sample."""
    for sample in _periods(case, target, seconds, **kwargs):
        estimator.update(*sample)
        assert estimator.physical


@pytest.mark.parametrize(
    "mass, offset",
    [(10.0, [0.0, 0.0, 0.3]), (140.0, [0.0, 0.0, 0.5]), (2000.0, [1.5, -0.5, 0.8])],
)
def test_exact_data_identify_the_target(case1, mass, offset):
    """Exact encoders and wrist readings of a smooth motion: from the 50 kg prior the
    estimate reaches the true body, far from the prior too (no bound holds it), with its
    covariance covering the error."""
    target = TargetParams(mass, tuple(np.array([0.4, 0.4, 0.2]) * mass), tuple(offset))
    prior = case1.controller_config.estimated_target.inertia_in_ee()
    estimator = GraspedInertiaEstimator(prior, window=0.1)
    _run(case1, target, estimator, 3.0)
    truth = target.inertia_in_ee().toDynamicParameters()
    assert estimator.identified and estimator.updates > 20
    assert estimator.mass == pytest.approx(mass, rel=1e-3)
    assert np.allclose(estimator.parameters[1:4] / estimator.mass, offset, atol=1e-3)
    assert_rel_close(estimator.parameters[4:], truth[4:], 1e-2, "inertia about the ee origin")


@pytest.mark.parametrize("seed", [3, 4])
def test_velocity_noise_does_not_make_a_heavy_body_lighter(case1, seed):
    """Errors in variables: the realistic encoders' and navigation's velocity noise (1e-3
    rad/s, 1e-3 m/s) on both sides of the momentum relation biases least squares towards a
    lighter body, most for a heavy one that barely moves. The maximum-likelihood fit
    weighs each window by the noise the velocities carry at its pi: a 2000 kg body comes
    out within 5 % and within its own covariance (NEES below chi2(10)'s 99.9 % point)."""
    target = TargetParams(2000.0, (800.0, 800.0, 400.0), (0.5, 0.0, 0.5))
    prior = case1.controller_config.estimated_target.inertia_in_ee()
    estimator = GraspedInertiaEstimator(prior, window=0.2)
    _run(case1, target, estimator, 12.0, noise_std=0.1, seed=seed, velocity_noise_std=1e-3)
    truth = target.inertia_in_ee().toDynamicParameters()
    error = estimator.parameters - truth
    assert estimator.mass == pytest.approx(2000.0, rel=0.05)
    assert error @ np.linalg.solve(estimator.covariance, error) < 29.6


def test_the_estimate_stays_physical_under_noise_and_a_dead_sensor(case1):
    """1 N of noise on every reading (ten times the realistic profile), or a dead wrist
    (the reading is its tare value): the estimate stays a physical body (asserted at every
    sample) and momentum conservation, which needs no wrist, still finds the mass."""
    target = case1.sim.target
    prior = case1.controller_config.estimated_target.inertia_in_ee()
    for kwargs in ({"noise_std": 1.0}, {"dead": True}):
        estimator = GraspedInertiaEstimator(prior, window=0.1)
        _run(case1, target, estimator, 3.0, **kwargs)
        assert estimator.identified
        assert estimator.mass == pytest.approx(140.0, rel=0.02), kwargs


def test_the_momentum_alone_identifies_without_the_wrist(case1):
    target = case1.sim.target
    prior = case1.controller_config.estimated_target.inertia_in_ee()
    estimator = GraspedInertiaEstimator(prior, window=0.1, wrist_impulse=False)
    _run(case1, target, estimator, 3.0, dead=True)
    assert estimator.mass == pytest.approx(140.0, rel=1e-3)


def test_a_frozen_estimate_is_the_prior(case1):
    prior = case1.controller_config.estimated_target.inertia_in_ee()
    estimator = GraspedInertiaEstimator(prior, window=0.1, frozen=True)
    _run(case1, case1.sim.target, estimator, 1.0)
    assert estimator.updates == 0 and estimator.samples == 0
    np.testing.assert_allclose(estimator.parameters, prior.toDynamicParameters(), atol=1e-12)


def test_the_estimator_refuses_a_non_finite_sample(case1):
    estimator = GraspedInertiaEstimator(case1.sim.target.inertia_in_ee())
    before = estimator.parameters.copy()
    R, zero, H_e, H_em = np.eye(3), np.zeros(6), np.eye(6), np.zeros((6, 7))
    bad = np.r_[np.nan, np.zeros(5)]
    with pytest.raises(ValueError, match="non-finite"):
        estimator.update(R, zero, np.zeros(7), H_e, H_em, np.zeros(3), bad, 1e-3)
    assert estimator.samples == 0 and np.array_equal(estimator.parameters, before)
    assert estimator._window is None and estimator._last_velocities is None


def test_a_background_fit_is_the_inline_one_taken_later(case1):
    """``background``: the same samples give the same estimate as inline, taken by the
    first update after the worker ends; waiting for it at each window's close gives the
    inline estimator's sequence of estimates to the bit."""
    prior = case1.controller_config.estimated_target.inertia_in_ee()
    inline = GraspedInertiaEstimator(prior, window=0.1)
    background = GraspedInertiaEstimator(prior, window=0.1, background=True)
    assert background.background and not inline.background
    changed = 0
    for sample in _periods(case1, case1.sim.target, 1.5):
        updated = inline.update(*sample)
        assert not background.update(*sample)  # a fit is never taken in the step that starts it
        if updated:
            assert background.wait()
            changed += 1
            np.testing.assert_array_equal(background.parameters, inline.parameters)
            np.testing.assert_array_equal(background.covariance, inline.covariance)
    assert changed == inline.updates == background.updates > 5
    background.close()


def test_a_background_fit_never_holds_the_step_and_a_reset_drops_it(case1):
    """While the worker is busy the updates go on, the estimate stays what it was; a fit of
    the data before a reset is dropped when it ends."""
    prior = case1.controller_config.estimated_target.inertia_in_ee()
    estimator = GraspedInertiaEstimator(prior, window=0.1, min_windows=4, background=True)
    release, started = threading.Event(), threading.Event()
    solve = estimator._solve

    def held_solve(problem):
        started.set()
        assert release.wait(60.0)
        return solve(problem)

    estimator._solve = held_solve
    periods = _periods(case1, case1.sim.target, 1.0)
    for sample in itertools.islice(periods, 400):  # 4 windows: a fit starts, then 0.1 s more
        estimator.update(*sample)
    assert started.wait(60.0) and estimator.updates == 0
    twin = copy.deepcopy(estimator)  # the controller's warm-up copies it: no worker, no fit
    assert twin.background and not twin.wait() and twin.updates == 0
    np.testing.assert_allclose(estimator.parameters, prior.toDynamicParameters(), atol=1e-12)
    release.set()
    assert estimator.wait() and estimator.updates == 1
    release.clear()
    for sample in itertools.islice(periods, 100):  # a window more: a fit starts, held
        estimator.update(*sample)
    estimator.reset()
    release.set()
    assert not estimator.wait() and estimator.updates == 0 and not estimator.identified
    np.testing.assert_allclose(estimator.parameters, prior.toDynamicParameters(), atol=1e-12)
    estimator.close()


@pytest.mark.parametrize("sync, background", [("exact", False), ("latest", True)])
def test_the_fit_runs_in_the_background_for_a_real_stack(sync, background):
    """``estimator.solve: auto``: inline in lock-step (every run the same), in a worker with
    ``sync: latest`` (hardware, where a step must not wait tens of ms for a fit)."""
    _, config = configs_from_files(scenario_files("recommended", "case1"), {"sync": sync})
    estimator = config.make_controller().estimator
    assert estimator.background is background
    estimator.close()
    # the in-process loop is lock-step whatever the file says: inline, every run the same
    assert not cached_scenario(
        scenario_files("recommended", "case1"), {"sync": sync}
    ).controller.estimator.background
