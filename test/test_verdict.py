"""The verdict checks every criterion: a run is converged only if all hold, diverged when
it stopped or lost physical validity; each criterion is shown with its value."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from space_robot_impedance.study.loop.closed_loop import ClosedLoopResult
from space_robot_impedance.study.loop.verdict import VerdictBands, judge

LIMIT = np.ones(7)


def _result(steps: int = 2000, **changes) -> ClosedLoopResult:
    """A synthetic run of ``steps`` ms that converged, with ``changes`` applied."""
    zeros6, zeros7 = np.zeros((steps, 6)), np.zeros((steps, 7))
    fields = {
        f.name: None
        for f in dataclasses.fields(ClosedLoopResult)
        if f.name not in ("diverged", "estimate_covariance")
    }
    base = {
        **{name: zeros6 for name in fields},
        "time": 1e-3 * np.arange(steps),
        "tau": zeros7,
        "joint_velocities": zeros7 + 0.1,
        "momentum": np.tile([0.0, 0.0, 0.0, 1.0, 2.0, 3.0], (steps, 1)),
        "base_orientation": np.tile([0.0, 0.0, 0.0, 1.0], (steps, 1)),
        "damped": np.zeros(steps, bool),
        "saturated": np.zeros(steps, bool),
        "estimate": np.tile([50.0, 0, 0, 25.0, 22.5, 0, 22.5, 0, 0, 10.0], (steps, 1)),
        "estimate_std": np.ones((steps, 10)),
        "sigma_ratio": np.full(steps, 0.05),
        "stop_contacts": np.zeros(steps, int),
        "speed_limit_events": np.zeros(steps, int),
    }
    base.update(changes)
    return ClosedLoopResult(**base)


def test_a_clean_run_converges():
    verdict = judge(_result(), LIMIT, 2.0, VerdictBands(window=1.0))
    assert verdict.converged and not verdict.diverged and verdict.failed == []
    assert "CONVERGED" in verdict.table() and verdict.as_dict()["stop_contacts_ok"]


def test_a_run_shorter_than_the_plan_and_the_window_is_too_short():
    """2 s of a 1.5 s plan judged over a 1 s window would judge the plan's transient: too
    short, never converged, whatever its criteria; 2 s of a 1 s plan is judged."""
    verdict = judge(_result(), LIMIT, 2.0, VerdictBands(window=1.0), plan_duration=1.5)
    assert all(c.ok for c in verdict.criteria) and not verdict.diverged
    assert not verdict.converged and verdict.outcome == "too short"
    assert verdict.as_dict()["too_short"] == "2 s run < the plan's 1.5 s + the 1 s window"
    assert "TOO SHORT" in verdict.table()
    assert judge(_result(), LIMIT, 2.0, VerdictBands(window=1.0), plan_duration=1.0).converged


@pytest.mark.parametrize(
    "change, failed",
    [
        ({"true_twist_error": np.full((2000, 6), 2e-3)}, "rms_twist_error_linear"),
        (
            {"true_pose_error": np.tile([0.0, 0.0, 0.02, 0.0, 0.0, 0.0], (2000, 1))},
            "max_pose_error_linear",
        ),
        (
            {"true_pose_error": np.tile([0.0, 0.0, 0.0, 0.0, 0.05, 0.0], (2000, 1))},
            "max_pose_error_angular",
        ),
        ({"stop_contacts": np.r_[np.zeros(1000, int), np.ones(1000, int)]}, "stop_contacts"),
        ({"speed_limit_events": np.r_[np.zeros(1999, int), 3]}, "speed_limit_events"),
        ({"damped": np.r_[np.zeros(1999, bool), True]}, "damped_steps"),
        ({"saturated": np.r_[np.zeros(1999, bool), True]}, "saturated_steps"),
        ({"sigma_ratio": np.r_[np.full(1000, 0.05), np.full(1000, 0.01)]}, "min_sigma_ratio"),
    ],
)
def test_any_failed_criterion_means_not_converged(change, failed):
    verdict = judge(_result(**change), LIMIT, 2.0, VerdictBands(window=1.0))
    assert not verdict.converged and not verdict.diverged
    assert verdict.failed == [failed], verdict.table()


def test_pose_counts_as_well_as_twist():
    """Twist at rest but the pose 5 cm off: a twist-only verdict would call this converged."""
    verdict = judge(
        _result(true_pose_error=np.tile([0.05, 0, 0, 0, 0, 0.0], (2000, 1))),
        LIMIT,
        2.0,
        VerdictBands(window=1.0),
    )
    assert not verdict.converged


@pytest.mark.parametrize(
    "change, why",
    [
        (
            {"time": 1e-3 * np.arange(1000), "momentum": np.tile([0, 0, 0, 1.0, 2, 3], (1000, 1))},
            "the run stopped",
        ),
        (
            {
                "momentum": np.r_[
                    np.tile([0, 0, 0, 1.0, 2, 3], (1000, 1)),
                    np.tile([0, 0, 0, 1.1, 2, 3], (1000, 1)),
                ]
            },
            "momentum drift",
        ),
        ({"joint_velocities": np.r_[np.zeros((1999, 7)), np.full((1, 7), 38.0)]}, "runaway"),
    ],
)
def test_divergence_covers_physical_validity(change, why):
    steps = len(change.get("time", np.zeros(2000)))
    result = _result(steps, **change) if steps != 2000 else _result(**change)
    verdict = judge(result, LIMIT, 2.0, VerdictBands(window=1.0))
    assert verdict.diverged and why in verdict.why_diverged and not verdict.converged


def test_lost_messages_counts_the_holes_of_a_bag():
    """A complete lock-step bag has steps + 1 messages on each per-step topic and one per
    telemetry instant from the contact on; every missing one is counted, surplus ones are
    not (a re-offered state is recorded twice), and a repeated stamp stands in for none."""
    from space_robot_impedance import topics
    from space_robot_impedance.study.runs.bag_analysis import (
        RunData,
        lost_messages,
        telemetry_count,
    )

    # 1 ms steps, contact at 0.2 s, telemetry every 10 ms: 0.2, 0.21, ..., 1.0 s
    telemetry = telemetry_count(1000, 1_000_000, 200_000_000, 10_000_000)
    assert telemetry == 81
    assert telemetry_count(1000, 1_000_000, 200_000_000, 0) == 801  # every state in contact
    assert telemetry_count(1000, 1_000_000, 205_000_000, 10_000_000) == 80  # first at 0.21 s
    counts = {topic.name: 1001 for topic in (topics.JOINT_STATES, topics.WRIST_WRENCH)}
    counts[topics.BASE_ODOM.name] = 1002
    counts |= {topic.name: telemetry for topic in topics.TELEMETRY_TOPICS}
    assert lost_messages(RunData("bag", counts=counts), 1000, telemetry) == 0
    counts[topics.WRIST_WRENCH.name] = 990
    counts[topics.TWIST.name] = telemetry - 3
    assert lost_messages(RunData("bag", counts=counts), 1000) == 11  # telemetry not asked
    assert lost_messages(RunData("bag", counts=counts), 1000, telemetry) == 14
    # a repeat does not hide a loss: 1001 joint states, one a stamp seen before
    repeats = {topics.JOINT_STATES.name: 1, topics.BASE_ODOM.name: 1}
    assert lost_messages(RunData("bag", counts=counts, repeats=repeats), 1000, telemetry) == 15
