"""The paper's scenarios in-process over 60 s: what the `recommended` and `paper` parameter
files do (docs/design.md, "Remedies"). The numbers pinned here are the ones the README reports."""

from __future__ import annotations

import numpy as np
import pytest

from space_robot_impedance.core.planner import expected_contact_state
from space_robot_impedance.params.scenarios import scenario_files
from space_robot_impedance.study.closed_loop import Scenario
from space_robot_impedance.study.verdict import judge

pytestmark = pytest.mark.slow

DURATION = 60.0
_runs: dict = {}


def run(family: str, case: str, duration: float = DURATION, **overrides):
    """(scenario after the run, result, stability report at the contact configuration)."""
    key = (family, case, duration, tuple(sorted(overrides.items())))
    if key not in _runs:
        scenario = Scenario.from_files(scenario_files(family, case), overrides)
        report = scenario.stability()
        _runs[key] = (scenario, scenario.run(duration), report)
    return _runs[key]


def _final_error(result, seconds: float = 1.0):
    tail = result.time >= result.time[-1] - seconds
    error = np.abs(result.velocity_error[tail])
    return error[:, :3].max(), error[:, 3:].max()


@pytest.mark.parametrize("case", ["case1", "case2", "impact"])
def test_recommended_with_force_feedback_converges(case):
    scenario, result, report = run("recommended", case)
    assert not result.diverged and len(result.time) == int(DURATION * 1000)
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
    scenario = Scenario.from_files(scenario_files("paper", "case1"), {"force_feedback": True})
    report = scenario.stability()
    assert 0.99 < np.max(np.abs(report.sensor_loop_eigenvalues)) < 1.0
    assert not report.stable and report.spectral_radius > 1.0001
    _, result, _ = run("paper", "case1", 30.0, force_feedback=True)
    error = np.linalg.norm(result.velocity_error, axis=1)
    assert (
        error[result.time >= 29.0].max()
        > 10 * error[(result.time > 4.0) & (result.time < 5.0)].max()
    )
    remedy = Scenario.from_files(scenario_files("recommended", "case1")).stability()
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


def test_the_tools_reveal_what_a_realistic_sensor_does_to_the_remedy():
    """Round 1's runner ignored sensor.* and its verdict looked at the twist only. With the
    realistic profile the online estimate goes negative (errors-in-variables) and the
    uncorrected bias offsets the pose: the verdict must say not converged, and why."""
    scenario = Scenario.from_files(scenario_files("recommended", "case1", "realistic"))
    result = scenario.run(12.0)
    verdict = judge(result, scenario.sim.robot.velocity_limit, 12.0)
    assert not verdict.converged and not verdict.diverged
    assert {"max_pose_error_linear", "rms_twist_error_linear"} <= set(verdict.failed), (
        verdict.table()
    )
    assert result.estimated_mass.min() < 0  # the physically impossible estimate of issue 13
