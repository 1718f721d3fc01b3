"""Stabilization trajectory after the grasp, and its nominal prediction (docs/design.md,
"Planner").

The planner starts from the grasp conditions it *expects* (the expected tumble rate, not
the measured one: that is what makes the impact case an error) and brings the
end-effector twist in the task frame smoothly to zero with a quintic time scaling:

    twist_d(t) = twist_0 (1 - s(t / T)),  s(u) = 10 u^3 - 15 u^4 + 6 u^5,  s = 1 for t >= T,

so the desired acceleration is continuous and zero at both ends. The desired pose moves
along the same screw: ``p_d = p_0 + v_0 sigma(t)``, ``R_d = exp(omega_0 sigma(t)) R_0`` with
``sigma(t) = integral of (1 - s)``; its rotation vector rate is exactly omega_d because the
axis is fixed.

From the estimated target (Table II) it also predicts the nominal motion of the compound
when the plan is followed exactly: the base pose and the internal wrench the planner
expects (the "desired" lines of Figs. 5 and 6).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NoReturn

import numpy as np
import pinocchio as pin

from .control import TaskReference, damped_pinv, pose_error
from .grasp import GraspConditions, contact_state
from .integration import rkmk4_step
from .kernels import all_finite, solve_vector
from .kinematics import relative_kinematics
from .model import Compound, FreeFloatingRobot, RobotState, TargetParams


@dataclass(frozen=True)
class StabilizationPlan:
    """Quintic decay of the end-effector twist in the task frame from ``start_twist``.

    Attributes:
        task_frame: 'inertial' (ee in world) or 'base' (ee relative to the base, base axes).
        duration: T [s], > 0.
        start_pose, start_twist: expected pose and twist at contact, in the task frame.
    """

    task_frame: str
    duration: float
    start_pose: pin.SE3
    start_twist: np.ndarray

    def __post_init__(self) -> None:
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration = {self.duration!r}: must be finite and > 0")

    def _scaling(self, t: float) -> tuple[float, float, float]:
        """(1 - s, d/dt (1 - s), sigma = integral of 1 - s) at t."""
        T = self.duration
        u = min(max(t / T, 0.0), 1.0)
        remaining = 1.0 - (10 * u**3 - 15 * u**4 + 6 * u**5)
        rate = -(30 * u**2 - 60 * u**3 + 30 * u**4) / T if t < T else 0.0
        sigma = T * (u - (2.5 * u**4 - 3 * u**5 + u**6))  # integral up to min(t, T)
        return remaining, rate, sigma

    def reference(self, t: float) -> TaskReference:
        remaining, rate, sigma = self._scaling(t)
        v0, w0 = self.start_twist[:3], self.start_twist[3:]
        pose = pin.SE3(
            pin.exp3(w0 * sigma) @ self.start_pose.rotation,
            self.start_pose.translation + v0 * sigma,
        )
        return TaskReference(
            pose=pose, twist=self.start_twist * remaining, acceleration=self.start_twist * rate
        )


def expected_contact_state(
    robot: FreeFloatingRobot, target: TargetParams, grasp: GraspConditions
) -> RobotState:
    """The contact state the planner expects: the expected tumble rate, no impact error."""
    return contact_state(robot, target, grasp, rate_error=0.0)


def task_pose_twist(
    robot: FreeFloatingRobot, state: RobotState, task_frame: str
) -> tuple[pin.SE3, np.ndarray]:
    """End-effector pose and twist in the task frame."""
    if task_frame == "inertial":
        return robot.ee_pose_twist(state)
    kin = relative_kinematics(robot, state.joint_positions, state.joint_velocities)
    return kin.pose, kin.twist


def plan_stabilization(
    robot: FreeFloatingRobot,
    estimated_target: TargetParams,
    grasp: GraspConditions,
    duration: float,
    task_frame: str = "base",
) -> StabilizationPlan:
    """The stabilization plan from the contact state the planner expects.

    The end-effector twist in the task frame decays to zero with a quintic time scaling over
    ``duration``; the desired pose moves along the same screw.

    Parameters
    ----------
    robot : FreeFloatingRobot
        The chaser.
    estimated_target : TargetParams
        The target the planner assumes (Table II), never the true one.
    grasp : GraspConditions
        The contact conditions, with the expected tumble rate.
    duration : float
        [s], > 0.
    task_frame : {"base", "inertial"}
        The frame the plan is written in.

    Returns
    -------
    StabilizationPlan
        ``reference(t)`` gives the task pose, twist and acceleration at t [s] from contact.
    """
    state = expected_contact_state(robot, estimated_target, grasp)
    pose, twist = task_pose_twist(robot, state, task_frame)
    return StabilizationPlan(
        task_frame=task_frame, duration=duration, start_pose=pose, start_twist=twist
    )


@dataclass(frozen=True)
class NominalPrediction:
    """What the planner expects along the plan, sampled every ``dt``.

    Attributes:
        time: (N,) [s]; base_position (N, 3); base_orientation (N, 4) quaternion x, y, z, w;
        base_twist (N, 6) world; wrench (N, 6): wrench of the estimated target on the ee
        in ``ee`` axes, about its origin (as the wrist sensor reads it); joint_positions,
        joint_velocities, joint_torques (N, n): the arm on the plan (the torques the
        compound's dynamics needs); sigma_ratio (N,): sigma_min / sigma_max of J.
    """

    time: np.ndarray
    base_position: np.ndarray
    base_orientation: np.ndarray
    base_twist: np.ndarray
    wrench: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    joint_torques: np.ndarray
    sigma_ratio: np.ndarray

    def wrench_at(self, t: float) -> np.ndarray:
        return np.array([np.interp(t, self.time, column) for column in self.wrench.T])


class NominalPredictor:
    """Integrate the compound with the estimated target while the arm follows the plan, as
    far as it is asked for: :meth:`until` extends the prediction to a later time, sample for
    sample the prediction of the whole horizon.

    The joints are prescribed, ``phi_ddot = J^+ (a_d - J_dot phi_dot)`` on the base-frame
    plan (with a stiff correction that keeps round-off from accumulating), and the base
    follows from the compound's momentum equations (Pinocchio's RNEA and CRBA): the
    unactuated base rows ``H_b a_b + (H_bm phi_ddot + c_b) = 0``; the self-motion is damped
    by ``nullspace_damping`` as the controller damps it. Only the base task frame
    can be followed this way for long; for the inertial frame the same prescription is
    applied to the relative motion the inertial plan implies at t = 0.

    :meth:`until` raises ValueError when the arm's dynamics are singular on the way; the
    prediction then ends at the last sample before (``failure`` says why).
    """

    def __init__(
        self,
        robot: FreeFloatingRobot,
        estimated_target: TargetParams,
        grasp: GraspConditions,
        plan: StabilizationPlan,
        horizon: float,
        dt: float = 1e-2,
        nullspace_damping: float = 0.0,
    ) -> None:
        if not (np.isfinite(horizon) and horizon > 0 and np.isfinite(dt) and dt > 0):
            raise ValueError(f"horizon = {horizon!r}, dt = {dt!r}: must be finite and > 0")
        self.robot, self.dt, self.nullspace_damping = robot, dt, nullspace_damping
        self.compound = Compound(robot, estimated_target)
        state = expected_contact_state(robot, estimated_target, grasp)
        self.relative_plan = (
            plan
            if plan.task_frame == "base"
            else plan_stabilization(robot, estimated_target, grasp, plan.duration, "base")
        )
        self.q, self.v = robot.q_forward(state), robot.v_forward(state)
        steps = int(np.ceil(horizon / dt - 1e-9)) + 1
        self.time = dt * np.arange(steps)
        n = robot.n_joints
        shapes = {
            "base_position": (3,),
            "base_orientation": (4,),
            "base_twist": (6,),
            "wrench": (6,),
            "joint_positions": (n,),
            "joint_velocities": (n,),
            "joint_torques": (n,),
            "sigma_ratio": (),
        }
        self.rows = {name: np.empty((steps, *shape)) for name, shape in shapes.items()}
        self.filled = 0  # samples computed so far
        self.failure: str | None = None

    def _accelerations(self, q: np.ndarray, v: np.ndarray, t: float) -> tuple[np.ndarray, float]:
        """(a, sigma_min / sigma_max of J) at (q, v) and plan time t."""
        robot, model, data = self.robot, self.compound.model, self.compound.data
        kin = relative_kinematics(robot, q[7:], v[6:])
        ref = self.relative_plan.reference(t)
        correction = -400.0 * pose_error(kin.pose, ref.pose) - 40.0 * (kin.twist - ref.twist)
        J_pinv, _, ratio = damped_pinv(kin.J, 1e-3)
        phi_ddot = J_pinv @ (ref.acceleration + correction - kin.drift)
        if self.nullspace_damping:
            phi_ddot -= self.nullspace_damping * (np.eye(len(phi_ddot)) - J_pinv @ kin.J) @ v[6:]
        a = np.concatenate([np.zeros(6), phi_ddot])
        bias = pin.rnea(model, data, q, v, a)[:6]
        H_b = pin.crba(model, data, q)[:6, :6]  # the full symmetric matrix (Pinocchio >= 3)
        a[:6] = -solve_vector(H_b, bias)
        if not all_finite(a[:6]) and all_finite(bias):  # as numpy.linalg.solve: singular H_b
            raise np.linalg.LinAlgError(f"singular base inertia at t = {t:.2f} s")
        return a, ratio

    def _next_sample(self) -> None:
        k, t, q, v = self.filled, float(self.time[self.filled]), self.q, self.v
        try:
            a, ratio = self._accelerations(q, v, t)
        except np.linalg.LinAlgError as error:
            self._fail(f"the arm's dynamics are singular at t = {t:.2f} s ({error})")
        now, rows, n = self.robot.state_from_forward(q, v), self.rows, self.robot.n_joints
        rows["base_position"][k] = now.base_position
        rows["base_orientation"][k] = now.base_orientation
        rows["base_twist"][k] = now.base_twist
        rows["wrench"][k] = self.compound.target_wrench_on_ee(q, v, a, frame="ee")
        rows["joint_positions"][k] = now.joint_positions
        rows["joint_velocities"][k] = now.joint_velocities
        model, data = self.compound.model, self.compound.data
        rows["joint_torques"][k] = pin.rnea(model, data, q, v, a)[6 : 6 + n]
        rows["sigma_ratio"][k] = ratio
        self.filled += 1
        if self.filled < len(self.time):
            try:
                self.q, self.v = rkmk4_step(
                    model,
                    q,
                    v,
                    lambda qq, vv, offset: self._accelerations(qq, vv, t + offset)[0],
                    self.dt,
                    a0=a,
                )
            except np.linalg.LinAlgError as error:
                self._fail(f"the integration fails after t = {t:.2f} s ({error})")

    def _fail(self, failure: str) -> NoReturn:
        self.failure, self.time = failure, self.time[: self.filled]
        raise ValueError(failure) from None

    def until(self, t: float) -> NominalPrediction:
        """The prediction from 0 to the first sample at or after ``t`` (all of it beyond):
        views of this predictor's arrays, which later samples extend past their end."""
        while self.filled < len(self.time) and (
            self.filled == 0 or self.time[self.filled - 1] < t
        ):
            self._next_sample()
        k = self.filled
        return NominalPrediction(
            time=self.time[:k], **{name: row[:k] for name, row in self.rows.items()}
        )


def predict_nominal(
    robot: FreeFloatingRobot,
    estimated_target: TargetParams,
    grasp: GraspConditions,
    plan: StabilizationPlan,
    horizon: float,
    dt: float = 1e-2,
    nullspace_damping: float = 0.0,
) -> NominalPrediction:
    """The :class:`NominalPredictor`'s prediction over the whole ``horizon``.

    Parameters
    ----------
    robot : FreeFloatingRobot
        The chaser.
    estimated_target : TargetParams
        The target the planner assumes.
    grasp : GraspConditions
        The contact conditions.
    plan : StabilizationPlan
        The arm follows it exactly.
    horizon : float
        [s] from contact.
    dt : float
        Sample period [s].
    nullspace_damping : float
        [1/s], as the controller's.

    Returns
    -------
    NominalPrediction
        The base motion and the wrist wrench the estimated compound gives (Figs. 5, 6
        "desired").

    Raises
    ------
    ValueError
        When the arm's dynamics turn singular along the plan, naming the time.
    """
    return NominalPredictor(
        robot, estimated_target, grasp, plan, horizon, dt, nullspace_damping
    ).until(horizon)


def plan_violations(
    robot: FreeFloatingRobot,
    nominal: NominalPrediction,
    sigma_margin: float,
    effort_fraction: float = 1.0,
) -> list[str]:
    """What the nominal prediction violates, each with the first time it does, earliest
    first: a joint beyond its position limits, its velocity limit or ``effort_fraction`` of
    its effort limit, or the Jacobian's singular value ratio below ``sigma_margin``. Empty =
    feasible."""
    found: list[tuple[float, str]] = []
    checks = (
        ("below its lower limit", nominal.joint_positions < robot.position_lower, "rad"),
        ("above its upper limit", nominal.joint_positions > robot.position_upper, "rad"),
        (
            "beyond its velocity limit",
            np.abs(nominal.joint_velocities) > robot.velocity_limit,
            "rad/s",
        ),
        (
            f"beyond {effort_fraction:g} of its effort limit",
            np.abs(nominal.joint_torques) > effort_fraction * robot.effort_limit,
            "N m",
        ),
    )
    values = (
        nominal.joint_positions,
        nominal.joint_positions,
        nominal.joint_velocities,
        nominal.joint_torques,
    )
    for (what, violated, unit), value in zip(checks, values, strict=True):
        for j in np.flatnonzero(violated.any(axis=0)):
            k = int(np.argmax(violated[:, j]))
            found.append(
                (
                    nominal.time[k],
                    f"joint '{robot.joint_names[j]}' {what} at t = {nominal.time[k]:.2f} s "
                    f"({value[k, j]:.3g} {unit})",
                )
            )
    low = nominal.sigma_ratio < sigma_margin
    if low.any():
        k = int(np.argmax(low))
        found.append(
            (
                nominal.time[k],
                f"near a singularity at t = {nominal.time[k]:.2f} s (sigma ratio "
                f"{nominal.sigma_ratio[k]:.3g} < {sigma_margin:g})",
            )
        )
    return [text for _, text in sorted(found, key=lambda pair: pair[0])]


#: the earliest violations a plan whose prediction runs away is refused with
MAX_REASONS = 3

AUTO_DURATIONS = (2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 25.0, 30.0, 40.0, 60.0)


def feasible_plan(
    robot: FreeFloatingRobot,
    estimated_target: TargetParams,
    grasp: GraspConditions,
    duration: float,
    task_frame: str = "base",
    sigma_margin: float = 0.02,
    nullspace_damping: float = 0.0,
    effort_fraction: float = 1.0,
    dt: float = 2e-2,
) -> tuple[StabilizationPlan, list[str]]:
    """(plan, violations): the plan of ``duration`` (0 = the shortest feasible of
    :data:`AUTO_DURATIONS`) and what its nominal prediction (the estimated target, up to the
    end of the plan plus one second) violates; empty when feasible.

    Raises ValueError, naming every violation and when it happens, when ``duration`` is 0
    and no candidate is feasible.
    """
    tried = []
    for T in AUTO_DURATIONS if duration == 0 else (duration,):
        plan = plan_stabilization(robot, estimated_target, grasp, T, task_frame)
        predictor = NominalPredictor(
            robot, estimated_target, grasp, plan, T + 1.0, dt, nullspace_damping
        )
        try:
            nominal, failure = predictor.until(T + 1.0), None
        except ValueError:  # what the prediction violated before it failed says why
            nominal, failure = predictor.until(T + 1.0), predictor.failure
        violations = plan_violations(robot, nominal, sigma_margin, effort_fraction)
        if failure is not None:  # after the first violations the prediction runs away
            later = len(violations) - MAX_REASONS
            violations = violations[:MAX_REASONS] + (
                [f"{later} more after", f"the prediction then fails: {failure}"]
                if later > 0
                else [f"the prediction then fails: {failure}"]
            )
        if not violations or duration != 0:
            return plan, [f"{T:g} s plan: {v}" for v in violations]
        tried.append(f"{T:g} s: " + "; ".join(violations))
    raise ValueError("no feasible plan (planner.duration auto) " + " | ".join(tried))
