"""Whether a closed-loop run converged, diverged, or neither: every criterion a user would
check, each with its value, its bound and its outcome (docs/design.md, "Verdicts").

Converged only if, over the last ``window`` seconds, the RMS relative end-effector twist
error *and* the largest pose error are within their bands, and over the whole run no joint
touched an end stop or exceeded its speed limit, no torque was clipped at its limit, no
pseudo-inverse was damped, the smallest singular-value ratio stayed above
``sigma_ratio_margin``, and the total momentum drifted by less than ``momentum_drift``
(relative). A run shorter than the plan plus the window is **too short**: its window
would judge the plan's transient, so it is never called converged. Diverged if the run
stopped early (non-finite state or torque, integrator failure), or lost physical validity:
momentum drift beyond ``momentum_lost``, or joint rates beyond ``rate_factor`` times their
limits.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ...topics import PLANT_COUNTERS, RECORDING_COUNTERS, SIM_COUNTERS
from .closed_loop import ClosedLoopResult


@dataclass(frozen=True)
class VerdictBands:
    """The bands of :func:`judge`; the defaults are the issue's realistic-sensor goals.

    Attributes:
        window: the final window of the error criteria [s].
        twist_linear, twist_angular: RMS of the norm of the relative twist error [m/s, rad/s].
        pose_linear, pose_angular: largest relative pose error in the window [m, rad].
        sigma_ratio_margin: smallest allowed sigma_min / sigma_max over the run.
        momentum_drift: largest relative momentum change for a converged run.
        momentum_lost: relative momentum change that means lost physical validity.
        rate_factor: joint rates beyond this times their limit mean a runaway.
    """

    window: float = 10.0
    twist_linear: float = 1e-3
    twist_angular: float = 1e-2
    pose_linear: float = 0.01
    pose_angular: float = 0.02
    sigma_ratio_margin: float = 0.02
    momentum_drift: float = 1e-6
    momentum_lost: float = 1e-3
    rate_factor: float = 3.0


@dataclass(frozen=True)
class Criterion:
    """One check: its value, its bound, and whether it passed (``value <= bound``, or
    ``value >= bound`` where ``at_least``)."""

    name: str
    value: float
    bound: float
    at_least: bool = False

    @property
    def ok(self) -> bool:
        return bool(self.value >= self.bound if self.at_least else self.value <= self.bound)


#: the names of :func:`judge`'s criteria, in order (a results file's columns)
CRITERION_NAMES = (
    "rms_twist_error_linear",
    "rms_twist_error_angular",
    "max_pose_error_linear",
    "max_pose_error_angular",
    "stop_contacts",
    "speed_limit_events",
    "saturated_steps",
    "damped_steps",
    "min_sigma_ratio",
    "momentum_drift",
)


@dataclass(frozen=True)
class Verdict:
    """The outcome of :func:`judge`."""

    criteria: tuple[Criterion, ...]
    diverged: bool
    why_diverged: str
    too_short: str = ""  # why the run cannot be judged converged; "" when it can

    @property
    def converged(self) -> bool:
        return not (self.diverged or self.too_short) and all(c.ok for c in self.criteria)

    @property
    def outcome(self) -> str:
        """``converged``, ``diverged``, ``too short`` or ``not converged``."""
        if self.diverged:
            return "diverged"
        if self.too_short:
            return "too short"
        return "converged" if self.converged else "not converged"

    @property
    def failed(self) -> list[str]:
        return [c.name for c in self.criteria if not c.ok]

    def as_dict(self) -> dict:
        return {
            "converged": self.converged,
            "diverged": self.diverged,
            "why_diverged": self.why_diverged,
            "too_short": self.too_short,
            **{c.name: c.value for c in self.criteria},
            **{f"{c.name}_ok": c.ok for c in self.criteria},
        }

    def table(self) -> str:
        lines = ["| criterion | value | bound | ok |", "|---|---:|---:|---|"]
        for c in self.criteria:
            sign = ">=" if c.at_least else "<="
            lines.append(
                f"| {c.name} | {c.value:.3g} | {sign} {c.bound:.3g} | {'yes' if c.ok else 'NO'} |"
            )
        state = {
            "converged": "CONVERGED",
            "diverged": f"DIVERGED ({self.why_diverged})",
            "too short": f"TOO SHORT ({self.too_short})",
            "not converged": "NOT CONVERGED",
        }[self.outcome]
        return "\n".join([*lines, f"\n{state}"])


def judge(
    result: ClosedLoopResult,
    velocity_limit: np.ndarray,
    duration: float,
    bands: VerdictBands = VerdictBands(),
    plan_duration: float = 0.0,
) -> Verdict:
    """The verdict of ``result``, a run meant to last ``duration`` seconds after the
    contact, of a plan of ``plan_duration`` seconds, for an arm with the joint
    ``velocity_limit`` (n,)."""
    h = result.momentum
    drift = float(np.max(np.linalg.norm(h - h[0], axis=1)) / max(np.linalg.norm(h[0]), 1e-300))
    rate_ratio = float(np.max(np.abs(result.joint_velocities) / velocity_limit))
    tail = result.time >= result.time[-1] - bands.window
    twist = result.true_twist_error[tail]
    pose = result.true_pose_error[tail]
    criteria = (
        Criterion(
            "rms_twist_error_linear",
            float(np.sqrt(np.mean(np.sum(twist[:, :3] ** 2, axis=1)))),
            bands.twist_linear,
        ),
        Criterion(
            "rms_twist_error_angular",
            float(np.sqrt(np.mean(np.sum(twist[:, 3:] ** 2, axis=1)))),
            bands.twist_angular,
        ),
        Criterion(
            "max_pose_error_linear",
            float(np.max(np.linalg.norm(pose[:, :3], axis=1))),
            bands.pose_linear,
        ),
        Criterion(
            "max_pose_error_angular",
            float(np.max(np.linalg.norm(pose[:, 3:], axis=1))),
            bands.pose_angular,
        ),
        Criterion("stop_contacts", float(result.stop_contacts[-1]), 0.0),
        Criterion("speed_limit_events", float(result.speed_limit_events[-1]), 0.0),
        Criterion("saturated_steps", float(np.sum(result.saturated)), 0.0),
        Criterion("damped_steps", float(np.sum(result.damped)), 0.0),
        Criterion(
            "min_sigma_ratio",
            float(np.min(result.sigma_ratio)),
            bands.sigma_ratio_margin,
            at_least=True,
        ),
        Criterion("momentum_drift", drift, bands.momentum_drift),
    )
    ran = float(result.time[-1] + (result.time[1] - result.time[0] if len(result.time) > 1 else 0))
    why = ""
    if result.diverged or ran < duration * (1 - 1e-9):
        why = f"the run stopped at t = {result.time[-1]:.3f} s (non-finite state or torque)"
    elif drift > bands.momentum_lost:
        why = f"momentum drift {drift:.2g} > {bands.momentum_lost:g}: physical validity lost"
    elif rate_ratio > bands.rate_factor:
        why = f"joint rates {rate_ratio:.2g} x their limits: a runaway"
    needed = plan_duration + bands.window
    too_short = (
        f"{duration:g} s run < the plan's {plan_duration:g} s + the {bands.window:g} s window"
        if duration < needed * (1 - 1e-9)
        else ""
    )
    return Verdict(criteria=criteria, diverged=bool(why), why_diverged=why, too_short=too_short)


def run_events(counters: Mapping, verdict: Mapping | None = None) -> list[str]:
    """What made a run unclean, each with its count (``"12 stop contacts"``): the
    simulator's protocol and limit counters (its status; not ``topics.RECORDING_COUNTERS``,
    which leave the run as it was), the messages its bag lost
    (``lost_messages``), and, from a verdict (``Verdict.as_dict()``), its damped and
    saturated steps and a divergence. Empty for a clean run."""
    events = [
        f"{counters[name]:g} {name.replace('_', ' ')}"
        for name in (*SIM_COUNTERS, *PLANT_COUNTERS, "lost_messages")
        if counters.get(name, 0) and name not in RECORDING_COUNTERS
    ]
    verdict = verdict or {}
    for name in ("damped_steps", "saturated_steps"):
        if verdict.get(name, 0):
            events.append(f"{verdict[name]:g} {name.replace('_', ' ')}")
    if verdict.get("diverged"):
        events.append(f"diverged ({verdict.get('why_diverged', '')})")
    elif counters.get("diverged"):
        events.append("diverged")
    return events
