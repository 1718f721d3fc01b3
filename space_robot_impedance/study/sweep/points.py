"""One point of a sweep, run in-process and judged: its results row."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...params.controller import PlanCache, PlanRefused
from ...topics import SIM_NODE
from ..loop.closed_loop import Scenario
from ..loop.verdict import judge
from .spec import Factor, SweepPoint, _element

#: the plans of this worker process: points that differ only in the plant share one
WORKER_PLANS = PlanCache()


def point_columns(point: SweepPoint, factors: Sequence[Factor]) -> dict[str, Any]:
    """The point's head and factor columns of its results row."""
    row: dict[str, Any] = {
        "point": point.index,
        "key": point.key,
        "sample": point.sample,
        "seed": point.seed,
    }
    assignment = dict(point.assignment)
    for factor in factors:
        if not factor.nodes:
            row[factor.name] = getattr(point, factor.parameter)
            continue
        if factor.scale:
            row[factor.columns[0]] = float(assignment[factor.name])
            continue
        value = (point.sim if factor.nodes[0] == SIM_NODE else point.controller)[factor.parameter]
        if len(factor.columns) > 1:
            row.update(zip(factor.columns, value, strict=True))
        else:
            row[factor.name] = _element(value, factor)
    return row


def run_point(point: SweepPoint, factors: Sequence[Factor] = ()) -> dict[str, Any]:
    """Run one point in-process and return its results row. Never raises: a planner
    refusal is the outcome ``refused``, any other exception ``error`` with its text."""
    started = time.perf_counter()
    row = point_columns(point, factors)
    try:
        scenario = Scenario.from_files(
            point.parameter_files, point.controller, point.sim, WORKER_PLANS
        )
    except PlanRefused as error:
        row.update(outcome="refused", converged=False, diverged=False, why=str(error))
    except Exception as error:  # noqa: BLE001 - a point's failure is its result
        row.update(_error(error))
    else:
        try:
            row.update(_judged(scenario, point))
        except Exception as error:  # noqa: BLE001
            row.update(_error(error))
    row["wall_time"] = time.perf_counter() - started
    return row


def _failed_row(point: SweepPoint, factors: Sequence[Factor], error: BaseException) -> dict:
    """The row of a point whose run raised outside :func:`run_point` (its worker died
    every time it was tried, or a custom ``run``)."""
    return {**point_columns(point, factors), **_error(error), "wall_time": float("nan")}


def _error(error: BaseException) -> dict[str, Any]:
    return {
        "outcome": "error",
        "converged": False,
        "diverged": False,
        "why": f"{type(error).__name__}: {error}",
    }


def _judged(scenario: Scenario, point: SweepPoint) -> dict[str, Any]:
    report = scenario.stability()
    result = scenario.run(point.duration)
    limit = scenario.sim.robot.velocity_limit
    verdict = judge(result, limit, point.duration, point.bands, scenario.plan.duration)
    outcome = verdict.outcome
    twist, pose = result.true_twist_error, result.true_pose_error
    return {
        "outcome": outcome,
        "converged": verdict.converged,
        "diverged": verdict.diverged,
        "why": verdict.why_diverged or verdict.too_short or ", ".join(verdict.failed),
        **{c.name: c.value for c in verdict.criteria},
        **{f"{c.name}_ok": c.ok for c in verdict.criteria},
        "final_twist_error_linear": float(np.linalg.norm(twist[-1, :3])),
        "final_twist_error_angular": float(np.linalg.norm(twist[-1, 3:])),
        "final_pose_error_linear": float(np.linalg.norm(pose[-1, :3])),
        "final_pose_error_angular": float(np.linalg.norm(pose[-1, 3:])),
        "peak_twist_error_linear": float(np.max(np.linalg.norm(twist[:, :3], axis=1))),
        "peak_pose_error_linear": float(np.max(np.linalg.norm(pose[:, :3], axis=1))),
        "peak_joint_rate_ratio": float(np.max(np.abs(result.joint_velocities) / limit)),
        "saturated_fraction": float(np.mean(result.saturated)),
        "final_estimated_mass": float(result.estimated_mass[-1]),
        "plan_duration": float(scenario.plan.duration),
        "report_stable": bool(report.stable),
        "spectral_radius": report.spectral_radius,
    }


# --- the results file ------------------------------------------------------------------
