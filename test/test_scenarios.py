"""The paper's scenarios in-process over 60 s: what the `recommended` and `paper` parameter
files do (docs/design.md, "Remedies"). The numbers pinned here are the ones docs/results.md
reports."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import ParallelRuns, cached_scenario, scenario_run

from space_robot_impedance.core.planner import expected_contact_state
from space_robot_impedance.params.resources import config_path
from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.study.loop.verdict import judge

pytestmark = pytest.mark.slow

DURATION = 60.0
CASES = ("case1", "case2", "impact")
#: every long run of this module, in the order its tests ask for them (on both cores)
RUNS = ParallelRuns(
    scenario_run,
    [("recommended", case, DURATION, "ideal", ()) for case in CASES]
    + [("recommended", case, DURATION, "realistic", ()) for case in CASES]
    + [("paper", "case1", 30.0, "ideal", (("force_feedback", True),))]
    + [("paper", case, DURATION, "ideal", (("force_feedback", False),)) for case in CASES[:2]],
)


@pytest.fixture(scope="module", autouse=True)
def _close_runs():
    yield
    RUNS.close()


def run(family: str, case: str, duration: float = DURATION, sensor: str = "ideal", **overrides):
    """(scenario after the run, result, stability report at the contact configuration)."""
    return RUNS.get((family, case, duration, sensor, tuple(sorted(overrides.items()))))


def _final_error(result, seconds: float = 1.0):
    tail = result.time >= result.time[-1] - seconds
    error = np.abs(result.velocity_error[tail])
    return error[:, :3].max(), error[:, 3:].max()


@pytest.mark.parametrize("case", CASES)
def test_recommended_with_force_feedback_converges(case):
    scenario, result, report = run("recommended", case)
    # a row every telemetry period (10 ms) to the end
    assert not result.diverged and len(result.time) == int(DURATION * 100)
    verdict = judge(result, scenario.sim.robot.velocity_limit, DURATION)
    assert verdict.converged, verdict.table()
    linear, angular = _final_error(result)
    assert linear < 1e-4 and angular < 1e-4, (linear, angular)
    assert not result.damped.any(), "the arm came near a singularity"
    assert not result.saturated.any()
    h = result.momentum
    assert np.max(np.linalg.norm(h - h[0], axis=1)) <= 1e-8 * np.linalg.norm(h[0])
    # the end-effector is at rest relative to the base, the compound keeps tumbling
    _, target_twist = scenario.plant.target_pose_twist()
    base_omega = result.base_twist[-1, 3:]
    assert np.linalg.norm(base_omega) > 1e-3
    np.testing.assert_allclose(target_twist[3:], base_omega, atol=1e-6)
    assert report.stable


@pytest.mark.parametrize("case", CASES)
def test_recommended_holds_with_the_realistic_sensor(case):
    """The realistic wrist sensor and encoders (noise, bias, drift, 200 Hz, one period late,
    quantized): over the last 10 s of 60 s the true relative twist and pose errors are in
    the issue's bands, no stop, no damped step, the estimate physical throughout."""
    scenario, result, _ = run("recommended", case, sensor="realistic")
    assert not result.diverged and len(result.time) == int(DURATION * 100)
    verdict = judge(result, scenario.sim.robot.velocity_limit, DURATION)
    assert verdict.converged, verdict.table()
    last = result.time >= DURATION - 10.0
    twist = result.true_twist_error[last]
    assert np.sqrt(np.mean(np.sum(twist[:, :3] ** 2, axis=1))) <= 1e-3
    assert np.sqrt(np.mean(np.sum(twist[:, 3:] ** 2, axis=1))) <= 1e-2
    assert np.max(np.linalg.norm(result.true_pose_error[last, :3], axis=1)) <= 0.01
    assert np.max(np.linalg.norm(result.true_pose_error[last, 3:], axis=1)) <= 0.02
    assert result.stop_contacts[-1] == 0 and result.speed_limit_events[-1] == 0
    assert not result.damped.any()
    assert np.all(result.estimated_mass > 0) and scenario.controller.estimator.physical
    # the tare took out the bias the profile puts on the sensor
    bias = np.asarray(scenario.sim.sensor.wrench_bias)
    np.testing.assert_allclose(scenario.controller.tare.offset, bias, atol=0.02)
    h = result.momentum
    assert np.max(np.linalg.norm(h - h[0], axis=1)) <= 1e-6 * np.linalg.norm(h[0])


def test_recommended_impact_starts_off_by_the_rate_error():
    """The end-effector's world angular velocity starts 0.05 rad/s off what the planner expects."""
    scenario, result, _ = run("recommended", "impact")
    config = scenario.controller_config
    expected = expected_contact_state(config.robot, config.estimated_target, config.grasp)
    offset = result.ee_twist_world[0, 3:] - config.robot.ee_twist(expected)[3:]
    axis = np.array(config.grasp.tumble_axis) / np.linalg.norm(config.grasp.tumble_axis)
    np.testing.assert_allclose(offset, 0.05 * axis, atol=1e-12)
    assert np.linalg.norm(result.velocity_error[0]) > 0.01  # so the run does start with an error


def test_paper_force_feedback_with_a_causal_sensor_is_unstable():
    """The sensor's one-step loop gain is just below 1, the sampled loop has a mode
    outside the unit circle, and the error grows."""
    scenario = cached_scenario(scenario_files("paper", "case1"), {"force_feedback": True})
    report = scenario.stability()
    assert 0.99 < np.max(np.abs(report.sensor_loop_eigenvalues)) < 1.0
    assert not report.stable and report.spectral_radius > 1.0001
    _, result, _ = run("paper", "case1", 30.0, force_feedback=True)
    error = np.linalg.norm(result.velocity_error, axis=1)
    assert (
        error[result.time >= 29.0].max()
        > 10 * error[(result.time > 4.0) & (result.time < 5.0)].max()
    )
    remedy = cached_scenario(scenario_files("recommended", "case1")).stability()
    assert np.max(np.abs(remedy.sensor_loop_eigenvalues)) < 0.6


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_paper_without_force_feedback_does_not_converge(case):
    """Without force feedback the unmeasured wrench keeps the error at the percent level
    (measured: case 1 ~1e-2, case 2 ~1e-1 by 60 s); it must not be mistaken for convergence."""
    scenario, result, report = run("paper", case, force_feedback=False)
    verdict = judge(result, scenario.sim.robot.velocity_limit, DURATION)
    assert not verdict.converged and "rms_twist_error_linear" in verdict.failed, verdict.table()
    linear, angular = _final_error(result)
    assert max(linear, angular) > 1e-3
    assert max(linear, angular) < 1.0
    assert not report.stable


def test_the_reading_fed_back_at_full_rate_fails_with_the_realistic_sensor():
    """The remedy with the reading in the torque at full rate (with the tare,
    the delay and the filter compensated) against the realistic sensor: the reading's error
    acts as Lambda_d G delta and the verdict must say not converged, naming the twist."""
    scenario = cached_scenario(
        scenario_files("recommended", "case1", "realistic"),
        {"wrench_correction_bandwidth": 1e9},
    )
    result = scenario.run(12.0)
    verdict = judge(result, scenario.sim.robot.velocity_limit, 12.0)
    assert not verdict.converged, verdict.table()
    assert "rms_twist_error_angular" in verdict.failed, verdict.table()
    assert scenario.controller.estimator.physical  # the estimate is not what fails


def test_the_stability_report_carries_the_sensor_stages_and_sees_an_unknown_delay():
    """The sensor's low-pass and delay line are states of the linearized loop. Realistic
    profile (no correction: the reading reaches the torque only through the estimate, held):
    the sensor loop is the low-pass alone, its pole exp(-2 pi 200 Hz T). The ideal profile's
    full-rate reading with a one-period delay the controller is not told of: the report says
    unstable, and the run saturates the drives and fails, as it predicts."""
    from space_robot_impedance.tools.stability_report import reading_path

    realistic = cached_scenario(scenario_files("recommended", "case1", "realistic"))
    assert "do not move these eigenvalues" in reading_path(realistic)
    report = realistic.stability()
    assert report.stable and len(report.eigenvalues) == 21 + 6 + 6
    np.testing.assert_allclose(
        np.max(np.abs(report.sensor_loop_eigenvalues)), np.exp(-2 * np.pi * 200 * 1e-3), 1e-6
    )
    late = cached_scenario(
        scenario_files("recommended", "case1", "ideal"), sim_overrides={"sensor.delay_periods": 1}
    )
    assert "its filter and delay are states of this loop" in reading_path(late)
    report = late.stability()
    assert not report.stable and np.max(np.abs(report.sensor_loop_eigenvalues)) > 10
    result = late.run(3.0)
    verdict = judge(result, late.sim.robot.velocity_limit, 3.0)
    assert not verdict.converged and result.saturated.mean() > 0.5, verdict.table()


def test_the_stability_along_the_plan_has_every_point_and_says_where_it_is_worst():
    """Frozen-time linearizations at rest and along the plan (with the contact's momentum) for
    the true target and the four corners. The rest point is the report; at the plan's end the
    arm holds the end-effector and every mode decays; at contact, with the tumble's momentum,
    the frozen-time modulus exceeds 1 by a few 1e-5 for every target: a conservative test for
    this time-varying loop (the runs converge), so it is a margin, not the verdict."""
    scenario = cached_scenario(scenario_files("recommended", "case1", "realistic"))
    along = scenario.stability_along_plan(fractions=(0.0, 1.0))
    assert len(along.points) == 5 * 3
    true = {p.time: p for p in along.points if p.target == "true"}
    rest = scenario.stability()
    np.testing.assert_allclose(
        np.sort(np.abs(true[None].report.eigenvalues)),
        np.sort(np.abs(rest.eigenvalues)),
        atol=1e-9,
    )
    assert true[scenario.plan.duration].report.stable
    assert 1.0 < true[0.0].largest_modulus < 1.0 + 1e-4
    worst = along.worst()
    assert worst.largest_modulus == max(p.largest_modulus for p in along.points)
    assert not along.robust and worst.time == 0.0


#: the example second robot (docs/own_arm.md), layered after a scenario's files as a user's
ORBITER6 = config_path("robots/orbiter6/orbiter6.yaml")
#: its runs here: a 10 s plan instead of 20 s, judged after 20 s (the plan and the window)
SHORT_PLAN = {"planner.duration": 10.0}


def test_the_example_second_robot_converges_in_process():
    """orbiter6 -- six joints of other names, another base and tool frame, another bus -- from
    its one parameter file, with the realistic sensor: converged by every criterion of the
    verdict, the target identified, and the stability report's loop stable."""
    files = [*scenario_files("recommended", "case1", "realistic"), ORBITER6]
    scenario = cached_scenario(files, SHORT_PLAN)
    robot = scenario.sim.robot
    assert robot.n_joints == 6 and robot.joint_names[0] == "shoulder_pan"
    assert robot.base_link == "bus" and scenario.sim.values["ee_frame"] == "tool0"
    result = scenario.run(20.0)
    verdict = judge(result, robot.velocity_limit, 20.0, plan_duration=scenario.plan.duration)
    assert verdict.converged and not verdict.failed, verdict.table()
    assert abs(result.estimated_mass[-1] / scenario.sim.target.mass - 1.0) < 0.25
    assert scenario.stability().stable
