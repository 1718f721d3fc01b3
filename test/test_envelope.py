"""The robustness envelope: one factor at a time around recommended/case1 with the
realistic sensor, 35 s runs. Every row converges by the verdict or is refused by the planner
before it runs; none runs away unflagged; the stability report agrees with every run. The
envelope table of docs/results.md is this one."""

from __future__ import annotations

import re

import pytest
from helpers import ParallelRuns

from space_robot_impedance.params.controller import PlanRefused
from space_robot_impedance.study.loop.envelope import (
    CASES,
    ENVELOPE,
    run_row,
    scaled_urdf,
    scenario_for,
)
from space_robot_impedance.study.loop.verdict import VerdictBands

pytestmark = pytest.mark.slow

#: the case the noise seed decided before the identification: recommended/case2, realistic
CASE2 = next(row for row in CASES if row.name == "recommended/case2, realistic sensor")
SEEDS = range(1, 7)

#: the rows' 35 s runs, then case 2's over the seeds, on both cores in the tests' order
ROWS = ParallelRuns(
    run_row, [(row, 35.0) for row in ENVELOPE] + [(CASE2, 60.0, seed) for seed in SEEDS]
)


@pytest.fixture(scope="module", autouse=True)
def _close_rows():
    yield
    ROWS.close()


@pytest.mark.parametrize("row", ENVELOPE, ids=[row.name for row in ENVELOPE])
def test_each_row_converges_or_is_refused_before_it_runs(row):
    result = ROWS.get((row, 35.0))
    if result.refusal is None:
        assert result.verdict.converged, f"{row.name}\n{result.verdict.table()}"
        # the stability report at the contact configuration agrees with the run
        assert result.report_stable
    else:
        assert "infeasible plan" in result.refusal or "no feasible plan" in result.refusal


def test_the_planner_refuses_the_fast_tumble_with_the_long_plan_and_says_when():
    """0.1 rad/s with the 20 s plan stretches the elbow: the refusal names, earliest first,
    what the nominal prediction violates (near a singularity at about 6.6 s, then joint
    speeds), and where it runs away, in words; with planner.duration auto the shortest
    feasible plan runs."""
    fast = next(row for row in ENVELOPE if row.name == "tumble 0.1 rad/s, 20 s plan")
    with pytest.raises(PlanRefused) as refused:
        scenario_for(fast)
    text = str(refused.value)
    assert re.search(r"^infeasible plan: 20 s plan: near a singularity at t = 6\.\d\d s", text)
    assert "beyond its velocity limit" in text and "more after" in text
    assert "the prediction then fails: the integration fails after t = 6." in text
    assert "e+" not in text.split("then fails")[0] and "theta" not in text, text
    auto = next(row for row in ENVELOPE if "auto" in row.name)
    assert scenario_for(auto).plan.duration <= 10.0


def test_the_control_model_of_the_mass_row_is_heavier(tmp_path):
    """The +10 % row's controller really uses other link masses than the plant."""
    import pinocchio as pin

    from space_robot_impedance.core.model import FreeFloatingRobot
    from space_robot_impedance.params.resources import default_urdf

    plant = FreeFloatingRobot.from_urdf(default_urdf(), ee_frame="ee")
    heavier = FreeFloatingRobot.from_urdf(scaled_urdf(1.1, tmp_path), ee_frame="ee")
    mass = [sum(i.mass for i in robot.model.inertias) for robot in (plant, heavier)]
    assert mass[1] == pytest.approx(1.1 * mass[0], rel=1e-12)
    assert isinstance(heavier.model, pin.Model)


@pytest.mark.parametrize("seed", SEEDS)
def test_case2_converges_on_every_noise_seed_within_half_its_band(seed):
    """recommended/case2 with the realistic sensor, whose barely damped translational
    impedance made the noise seed decide the verdict: 60 s runs converge by every criterion
    on each seed, the RMS linear twist error of the last 10 s at most half the band, and the
    body identified (mass within 20 %)."""
    result = ROWS.get((CASE2, 60.0, seed))
    assert result.verdict.converged, result.verdict.table()
    rms = {c.name: c.value for c in result.verdict.criteria}["rms_twist_error_linear"]
    assert rms <= 0.5 * VerdictBands().twist_linear, rms
    assert abs(result.identification.mass_error) < 0.2, result.identification
