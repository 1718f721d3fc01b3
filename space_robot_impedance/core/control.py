"""Operational-space impedance control of the free-floating robot (the paper's §V).

Without force measurement, eqs (16)–(18):
    F_i = -H_em phi_ddot = H_e y + c_e                                  (16)
    y   = x_d_ddot - Lambda_d^-1 (D_d x_tilde_dot + K_d x_tilde)        (17)
    tau = -Hm_hat H_em^+ F_i + cm_hat                                   (18)
With force measurement, eqs (21)–(23):
    F_i = H_e y + c_e - F_e                                             (21)
    y   as (17) (the paper's (22) prints x_e_dot for x_tilde_dot)       (22)
    tau = -Hm_hat H_em^+ F_i + cm_hat + H_em^T H_e^-1 F_e               (23)

Both are affine in the wrench the law uses, ``tau = tau0 + B F_used`` (F_used = 0 without
force feedback); :func:`impedance_law` returns tau0 and B, so that the causal-sensor remedy
and the ideal sensor can solve for a wrench that depends on tau.

Task frames (docs/design.md, "Task frames"):

* ``inertial``: x_e is the end-effector pose in ``world``, the paper literally.
* ``base``: x_e is the end-effector pose relative to the base, in base axes. The same
  impedance gives a desired relative acceleration y; the arm Jacobian turns it into joint
  accelerations, ``phi_ddot = J^+ (y - J_dot phi_dot)``, and the reduced dynamics (2) into
  torques, ``tau = Hm_hat phi_ddot + cm_hat + H_em^T H_e^-1 F_used`` as in (18)/(23).

Errors: x_tilde = (p - p_d, log3(R R_d^T)) (world-frame rotation vector of the orientation
error, axes of the task frame), x_tilde_dot = twist - twist_d, x_tilde_ddot = twist rate -
desired twist rate.

Exact closed loop (what (19)–(20) should read for a torque-level law): with the plant's
true wrench F_e, the impedance residual is

    Lambda_d x_tilde_ddot + D_d x_tilde_dot + K_d x_tilde = Lambda_d G (F_e - F_used)

with ``G = H_e^-1 (I + H_em Hm_hat^-1 H_em^T H_e^-1)`` (= Lambda^-1 + Lambda_b^-1, the
coefficient of F_e in (4)) in the inertial frame, and ``G = J Hm_hat^-1 Jm_star^T`` in the
base frame. The printed (19) keeps only H_e^-1; (20) prints Lambda_b for Lambda_d.
Null-space joint damping ``-k (I - A^+ A) phi_dot`` (A = H_em or J) leaves it unchanged.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from .dynamics import InvertedChain, inverted_chain, inverted_views
from .estimation import GraspedInertiaEstimator, spatial_inertia_world, velocity_wrench_world
from .frames import rotate6
from .kernels import all_finite, kernel, matmul, matvec, solve, solve_vector, symmetric_eigen
from .kinematics import relative_kinematics
from .model import FreeFloatingRobot, RobotState
from .wrist import WrenchPredictor, WristTare

TASK_FRAMES = ("inertial", "base")


def _six_vector(name: str, values) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {values!r}: must be 6 numbers") from None
    if array.shape != (6,):
        raise ValueError(f"{name} = {values!r}: must have 6 elements (x, y, z, roll, pitch, yaw)")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} = {values!r}: must be finite")
    return array


@kernel
def commanded_acceleration(
    x_d_ddot: np.ndarray,
    damping_ratio: np.ndarray,
    stiffness_ratio: np.ndarray,
    x_tilde: np.ndarray,
    x_tilde_dot: np.ndarray,
) -> np.ndarray:
    """Eq (17): y = x_d_ddot - Lambda_d^-1 (D_d x_tilde_dot + K_d x_tilde), the two ratios
    of a diagonal impedance given."""
    return x_d_ddot - damping_ratio * x_tilde_dot - stiffness_ratio * x_tilde


@dataclass(frozen=True)
class ImpedanceGains:
    """Diagonal desired inertia, damping and stiffness (x, y, z, roll, pitch, yaw).

    Units: Lambda_d [kg, kg m^2], D_d [N s/m, N m s/rad], K_d [N/m, N m/rad]. Only the
    ratios Lambda_d^-1 D_d and Lambda_d^-1 K_d shape the motion (17); Lambda_d itself
    scales the response to the uncancelled wrench (20).
    """

    Lambda_d: np.ndarray
    D_d: np.ndarray
    K_d: np.ndarray

    def __post_init__(self) -> None:
        for name in ("Lambda_d", "D_d", "K_d"):
            object.__setattr__(self, name, _six_vector(name, getattr(self, name)))
        if np.any(self.Lambda_d <= 0):
            raise ValueError(f"Lambda_d = {self.Lambda_d.tolist()}: must be > 0")
        if np.any(self.K_d <= 0):
            raise ValueError(f"K_d = {self.K_d.tolist()}: must be > 0")
        if np.any(self.D_d < 0):
            raise ValueError(f"D_d = {self.D_d.tolist()}: must be >= 0")
        # the two ratios (17) uses, once
        object.__setattr__(self, "_damping_ratio", self.D_d / self.Lambda_d)
        object.__setattr__(self, "_stiffness_ratio", self.K_d / self.Lambda_d)

    def commanded_acceleration(
        self, x_d_ddot: np.ndarray, x_tilde: np.ndarray, x_tilde_dot: np.ndarray
    ) -> np.ndarray:
        """Eq (17): y = x_d_ddot - Lambda_d^-1 (D_d x_tilde_dot + K_d x_tilde)."""
        return commanded_acceleration(
            x_d_ddot, self._damping_ratio, self._stiffness_ratio, x_tilde, x_tilde_dot
        )

    def impedance_residual(
        self, e: np.ndarray, e_dot: np.ndarray, e_ddot: np.ndarray
    ) -> np.ndarray:
        return self.Lambda_d * e_ddot + self.D_d * e_dot + self.K_d * e


@dataclass(frozen=True)
class TaskReference:
    """Desired pose, twist and twist rate of the end-effector in the task frame."""

    pose: pin.SE3
    twist: np.ndarray
    acceleration: np.ndarray


@kernel
def log3(R: np.ndarray) -> np.ndarray:
    """The rotation vector of a rotation matrix (``pin.log3``, to round-off; test_control).

    The angle from atan2 of the antisymmetric and the symmetric parts (accurate at every
    angle); the axis from the antisymmetric part, or within 0.14 rad of pi, where that part
    vanishes, from the symmetric part: ``R + R^T = 2 cos(theta) I + 2 (1 - cos(theta)) u u^T``.
    """
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # 2 sin(theta) u
    cos_theta = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    sin_theta = 0.5 * np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    theta = np.arctan2(sin_theta, cos_theta)
    if cos_theta > -0.99:
        # theta / (2 sin theta), its Taylor series where the division loses digits
        if sin_theta > 1e-4:
            return (0.5 * theta / sin_theta) * w
        return (0.5 + theta * theta / 12.0) * w
    k = 0  # the axis' largest component, from the diagonal
    for i in range(1, 3):
        if R[i, i] > R[k, k]:
            k = i
    u = np.empty(3)
    u[k] = np.sqrt(max(R[k, k] - cos_theta, 0.0) / (1.0 - cos_theta))
    if w[k] < 0:
        u[k] = -u[k]
    for i in range(3):
        if i != k:
            u[i] = (R[i, k] + R[k, i]) / (2.0 * (1.0 - cos_theta) * u[k])
    return (theta / np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])) * u


@kernel
def _pose_error(p: np.ndarray, R: np.ndarray, p_d: np.ndarray, R_d: np.ndarray) -> np.ndarray:
    x_tilde = np.empty(6)
    x_tilde[:3] = p - p_d
    x_tilde[3:] = log3(matmul(R, R_d.T))
    return x_tilde


def pose_error(pose: pin.SE3, desired: pin.SE3) -> np.ndarray:
    """x_tilde = (p - p_d, log3(R R_d^T))."""
    return _pose_error(pose.translation, pose.rotation, desired.translation, desired.rotation)


@kernel
def damped_pinv(A: np.ndarray, threshold: float) -> tuple[np.ndarray, bool, float]:
    """Pseudo-inverse of a wide matrix, damped near singularities.

    Exact (Moore–Penrose) while sigma_min >= threshold * sigma_max; below, damped least
    squares ``A^T (A A^T + lambda^2 I)^-1`` with ``lambda^2 = (threshold sigma_max)^2 -
    sigma_min^2``, continuous at the switch. Returns (pseudo-inverse, damped?,
    sigma_min / sigma_max).

    Both are ``A^T (A A^T + lambda^2 I)^-1`` (lambda = 0 above the threshold), taken from the
    eigen-decomposition of the small symmetric A A^T, whose eigenvalues are the sigma^2: a
    third of an SVD's cost, accurate to round-off times (sigma_max / sigma_min)^2 <= 1e6.
    """
    sigma2, V = symmetric_eigen(matmul(A, A.T))
    sigma2 = np.maximum(sigma2, 0.0)  # ascending
    ratio = np.sqrt(sigma2[0] / sigma2[-1])
    floor2 = threshold**2 * sigma2[-1]
    damped = sigma2[0] < floor2
    if damped:
        sigma2 = sigma2 + (floor2 - sigma2[0])
    return matmul(A.T, matmul(V / sigma2, V.T)), damped, ratio


@dataclass
class ImpedanceLaw:
    """One evaluation of the law: ``tau = tau0 + B F_used``.

    Attributes:
        tau0: (n,) torque with no wrench used ((18), or its base-frame version).
        B: (n, 6) d tau / d F_used ((23) minus (18)).
        placement, twist: actual end-effector (4, 4) placement and twist in the task
            frame; ``pose``: the placement as an SE3.
        errors: (3, 6) rows x_tilde, x_tilde_dot (the task errors) and y, the commanded
            task acceleration (17); also as the attributes of those names.
        damped: a pseudo-inverse was damped (near a singularity).
        sigma_ratio: sigma_min / sigma_max of the inverted matrix (J or H_em): the distance
            to a singularity.
        inverted: the inverted-chain dynamics at this state.
        task_frame: where the task is written; task_jacobian: J (base frame) or H_em.
        G (computed when asked): (6, 6) task acceleration per uncancelled wrench (exact
            closed loop).
    """

    tau0: np.ndarray
    B: np.ndarray
    placement: np.ndarray
    twist: np.ndarray
    errors: np.ndarray
    damped: bool
    sigma_ratio: float
    inverted: InvertedChain
    task_frame: str
    task_jacobian: np.ndarray

    @cached_property
    def pose(self) -> pin.SE3:
        return pin.SE3(self.placement)

    @property
    def x_tilde(self) -> np.ndarray:
        return self.errors[0]

    @property
    def x_tilde_dot(self) -> np.ndarray:
        return self.errors[1]

    @property
    def y(self) -> np.ndarray:
        return self.errors[2]

    @cached_property
    def G(self) -> np.ndarray:
        if self.task_frame == "inertial":
            return self.inverted.G
        inv = self.inverted
        return self.task_jacobian @ inv.Hm_hat_inv @ inv.generalized_jacobian.T


@kernel
def _impedance_law(
    inertial: bool,
    terms: np.ndarray,
    placement: np.ndarray,
    twist: np.ndarray,
    J: np.ndarray,
    drift: np.ndarray,
    desired_translation: np.ndarray,
    desired_rotation: np.ndarray,
    desired_twist: np.ndarray,
    desired_acceleration: np.ndarray,
    damping_ratio: np.ndarray,
    stiffness_ratio: np.ndarray,
    phi_dot: np.ndarray,
    nullspace_damping: float,
    singularity_threshold: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool, float, np.ndarray]:
    """(tau0, B) of (18) and (23) - (18), or their base-frame versions, with the errors
    (x_tilde, x_tilde_dot, y (17)), the pseudo-inverse's (damped, sigma ratio) and the
    task Jacobian; ``terms``: the inverted chain's packed blocks."""
    n = len(phi_dot)
    H_e, H_em, _, c_e, _, _, He_inv_Hem, Hm_hat, cm_hat, _, _, _ = inverted_views(terms, n)
    errors = np.empty((3, 6))
    errors[0] = _pose_error(
        placement[:3, 3], placement[:3, :3], desired_translation, desired_rotation
    )
    errors[1] = twist - desired_twist
    y = commanded_acceleration(
        desired_acceleration, damping_ratio, stiffness_ratio, errors[0], errors[1]
    )
    errors[2] = y
    A = H_em.copy() if inertial else J.copy()
    A_pinv, damped, sigma_ratio = damped_pinv(A, singularity_threshold)
    if inertial:
        F_i0 = matvec(H_e, y) + c_e  # (16); (21) subtracts F_used
        phi_ddot0 = -matvec(A_pinv, F_i0)
        B = matmul(Hm_hat, A_pinv) + He_inv_Hem.T  # (23) - (18)
    else:
        phi_ddot0 = matvec(A_pinv, y - drift)
        B = He_inv_Hem.T.copy()  # H_em^T H_e^-1 (H_e symmetric)
    if nullspace_damping != 0.0:
        # -k (I - A^+ A) phi_dot, without forming the projector
        phi_ddot0 = phi_ddot0 - nullspace_damping * (phi_dot - matvec(A_pinv, matvec(A, phi_dot)))
    tau0 = matvec(Hm_hat, phi_ddot0) + cm_hat  # (18)
    return tau0, B, errors, damped, sigma_ratio, A


def impedance_law(
    robot: FreeFloatingRobot,
    state: RobotState,
    reference: TaskReference,
    gains: ImpedanceGains,
    task_frame: str = "base",
    nullspace_damping: float = 0.0,
    singularity_threshold: float = 1e-3,
) -> ImpedanceLaw:
    """Eqs (16)–(18) and (21)–(23) at ``state``, in affine form (the module docstring).

    Parameters
    ----------
    robot : FreeFloatingRobot
        The control model: the chaser, no target.
    state : RobotState
        The measured state.
    reference : TaskReference
        Desired task pose, twist and acceleration at this instant.
    gains : ImpedanceGains
        Lambda_d, D_d, K_d (6 diagonal entries each).
    task_frame : {"base", "inertial"}
        The frame of the task: relative to the base (the paper's) or in ``world``.
    nullspace_damping : float
        [1/s]; 0 = none (the law as printed).
    singularity_threshold : float
        Below this ratio sigma_min / sigma_max the pseudo-inverse is damped.

    Returns
    -------
    ImpedanceLaw
        ``tau = tau0 + B F`` for any wrench F used (world axes about the ee origin), with the
        pose error x_tilde, the twist, G and the singular-value ratio.
    """
    if task_frame not in TASK_FRAMES:
        raise ValueError(f"task_frame = {task_frame!r}: must be one of {list(TASK_FRAMES)}")
    phi_dot = state.joint_velocities
    kin = relative_kinematics(robot, state.joint_positions, phi_dot)
    inv = inverted_chain(robot, state, kin)
    inertial = task_frame == "inertial"
    placement, twist = (inv.ee_placement, inv.x_e_dot) if inertial else (kin.placement, kin.twist)
    desired = reference.pose
    tau0, B, errors, damped, sigma_ratio, A = _impedance_law(
        inertial,
        inv.terms,
        placement,
        twist,
        kin.J,
        kin.drift,
        desired.translation,
        desired.rotation,
        reference.twist,
        reference.acceleration,
        gains._damping_ratio,
        gains._stiffness_ratio,
        phi_dot,
        nullspace_damping,
        singularity_threshold,
    )
    return ImpedanceLaw(
        tau0=tau0,
        B=B,
        placement=placement,
        twist=twist,
        errors=errors,
        damped=damped,
        sigma_ratio=sigma_ratio,
        inverted=inv,
        task_frame=task_frame,
        task_jacobian=A,
    )


@dataclass(frozen=True)
class ControllerSettings:
    """What the controller does; validated on construction.

    Attributes:
        gains: the impedance (Tables III/IV).
        force_feedback: False = (16)–(18), True = (21)–(23).
        task_frame: 'inertial' (the paper) or 'base'.
        nullspace_damping: k [1/s] of the joint self-motion damping; 0 = the paper.
        wrench_prediction: remedy for the causal sensor (force feedback only): the wrench
            under the new torque is predicted from the reading and the grasped body's
            inertia estimated online (:class:`~.wrist.WrenchPredictor`). False = the
            paper's law fed with the (tared) sensor reading as it is.
        force_feedback_gain: beta in (0, 1] scaling the used wrench; 1 = the paper.
        singularity_threshold: sigma_min / sigma_max below which pseudo-inverses are damped.
        control_period: [s] between steps (the filters of the wrist channel).
    """

    gains: ImpedanceGains
    force_feedback: bool = False
    task_frame: str = "base"
    nullspace_damping: float = 0.0
    wrench_prediction: bool = False
    force_feedback_gain: float = 1.0
    singularity_threshold: float = 1e-3
    control_period: float = 1e-3

    def __post_init__(self) -> None:
        if self.task_frame not in TASK_FRAMES:
            raise ValueError(
                f"task_frame = {self.task_frame!r}: must be one of {list(TASK_FRAMES)}"
            )
        if not (np.isfinite(self.nullspace_damping) and self.nullspace_damping >= 0):
            raise ValueError(
                f"nullspace_damping = {self.nullspace_damping!r}: must be finite and >= 0"
            )
        if not (np.isfinite(self.force_feedback_gain) and 0 < self.force_feedback_gain <= 1):
            raise ValueError(
                f"force_feedback_gain = {self.force_feedback_gain!r}: must be in (0, 1]"
            )
        if not (np.isfinite(self.singularity_threshold) and 0 <= self.singularity_threshold < 1):
            raise ValueError(
                f"singularity_threshold = {self.singularity_threshold!r}: must be in [0, 1)"
            )
        if not (np.isfinite(self.control_period) and self.control_period > 0):
            raise ValueError(f"control_period = {self.control_period!r}: must be > 0")


@dataclass
class ControlStep:
    """The output of one controller step, with what a figure or a check needs."""

    tau: np.ndarray
    F_used: np.ndarray
    law: ImpedanceLaw
    saturated: bool


@kernel
def _predicted_wrench(
    I_ee: np.ndarray, R: np.ndarray, x_e_dot: np.ndarray, terms: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """(F_hat0, W_hat) of :meth:`ImpedanceController.predicted_wrench` for the estimated
    body of spatial inertia ``I_ee`` (ee axes, about its origin), ee orientation R, with
    the inverted chain's packed blocks."""
    _, _, _, _, _, _, He_inv_Hem, _, _, Hm_hat_inv, d, G = inverted_views(terms, n)
    M = spatial_inertia_world(I_ee, R)
    b = velocity_wrench_world(I_ee, R, x_e_dot)
    rhs = np.empty((6, n + 1))
    rhs[:, 0] = matvec(M, d) + b
    rhs[:, 1:] = -matmul(M, matmul(He_inv_Hem, Hm_hat_inv))  # M A, A = -H_e^-1 H_em Hm_hat^-1
    solved = -solve(np.eye(6) + matmul(M, G), rhs)
    return solved[:, 0].copy(), solved[:, 1:].copy()


@kernel
def _affine_torque(
    beta: float, B: np.ndarray, W: np.ndarray, tau0: np.ndarray, F_at_zero: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """tau = tau0 + beta B (F_at_zero + W tau), solved; and the wrench used."""
    beta_B = beta * B
    lhs = np.eye(len(tau0)) - matmul(beta_B, W)
    tau = solve_vector(lhs, tau0 + matvec(beta_B, F_at_zero))
    return tau, beta * (F_at_zero + matvec(W, tau))


@kernel
def _saturate(tau: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, bool]:
    """tau clipped to +-limit, and whether it had to be."""
    clipped = np.minimum(np.maximum(tau, -limit), limit)
    return clipped, bool(np.any(clipped != tau))


@kernel
def _remedy_inputs(
    I_ee: np.ndarray,
    R: np.ndarray,
    x_e_dot: np.ndarray,
    terms: np.ndarray,
    n: int,
    tau_held: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the remedy needs at this state, in one compiled call: (F_hat0, W_hat) of
    :func:`_predicted_wrench` and F_hat(tau_held) = F_hat0 + W_hat tau_held in the sensor
    frame (the prediction the reading is compared with)."""
    F0, W = _predicted_wrench(I_ee, R, x_e_dot, terms, n)
    return F0, W, rotate6(R.T, F0 + matvec(W, tau_held))


@dataclass
class ImpedanceController:
    """The impedance controller with its state (tare, wrench predictor, inertia estimate).

    Args:
        robot: the chaser model (the control model: no target inside).
        settings: see :class:`ControllerSettings`.
        estimator: online estimate of the grasped body, used by ``wrench_prediction``.
        predictor: the wrist channel of ``wrench_prediction`` (default: an ideal sensor, no
            filter).
    """

    robot: FreeFloatingRobot
    settings: ControllerSettings
    estimator: GraspedInertiaEstimator | None = None
    predictor: WrenchPredictor = field(default_factory=lambda: WrenchPredictor(0.0, 0, 0.0))
    tare: WristTare = field(default_factory=WristTare)
    saturation_count: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        if self.settings.wrench_prediction and self.estimator is None:
            raise ValueError("wrench_prediction needs an estimator (GraspedInertiaEstimator)")

    def reset(self) -> None:
        """Back to before contact: estimate, predictor and tare restart."""
        self.saturation_count = 0
        self.tare.reset()
        self.predictor.reset()
        if self.estimator is not None:
            self.estimator.reset()

    def warm_up(self, state: RobotState, reference: TaskReference) -> None:
        """Two steps on a copy of this controller, which stays as it was: a process's first
        step loads the compiled kernels from disk (~0.2 s), which a node must not spend on
        its first state. A step that refuses ``state`` has warmed what it ran: the real
        states are judged by their own steps."""
        twin = copy.deepcopy(self)
        reading = np.zeros(6) if self.settings.force_feedback else None
        for _ in range(2):
            try:
                twin.step(state, reference, reading, np.zeros(self.robot.n_joints))
            except ValueError:
                return

    def law(self, state: RobotState, reference: TaskReference) -> ImpedanceLaw:
        s = self.settings
        return impedance_law(
            self.robot,
            state,
            reference,
            s.gains,
            s.task_frame,
            s.nullspace_damping,
            s.singularity_threshold,
        )

    def predicted_wrench(self, law: ImpedanceLaw) -> tuple[np.ndarray, np.ndarray]:
        """(F_hat0, W_hat): the wrench of the estimated grasped body on the end-effector as an
        affine function of the torque at this state, F_hat = F_hat0 + W_hat tau (world).

        With F_e = -(M x_e_ddot + b) and (4), x_e_ddot = A tau + G F_e + d, A = Jm_star
        Hm_hat^-1: F_hat0 = -(I + M G)^-1 (M d + b), W_hat = -(I + M G)^-1 M A.
        """
        inv = law.inverted
        return _predicted_wrench(
            self.estimator.inertia_matrix,
            inv.R_world_ee,
            inv.x_e_dot,
            inv.terms,
            len(inv.phi_dot),
        )

    def solve_with_wrench_model(
        self, law: ImpedanceLaw, F_at_zero: np.ndarray, W: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(tau, F_used) when the used wrench is affine in the torque, F = F_at_zero + W tau:
        tau = tau0 + beta B F(tau), solved exactly."""
        return _affine_torque(self.settings.force_feedback_gain, law.B, W, law.tau0, F_at_zero)

    def _predicted(
        self,
        law: ImpedanceLaw,
        reading: np.ndarray,
        tau_held: np.ndarray | None,
        adapt: bool,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The remedy: tau solved with F = F_hat0 + c + W_hat tau (module docstring of
        :mod:`.wrist`), then the estimate updated with this sample (it serves the next
        step). A torque that comes out non-finite reaches neither the estimate nor the
        predictor."""
        period = self.settings.control_period
        tau_held = np.zeros(self.robot.n_joints) if tau_held is None else np.asarray(tau_held)
        if not all_finite(tau_held):
            raise ValueError(f"non-finite held torque {tau_held.tolist()}")
        inv = law.inverted
        R = inv.R_world_ee
        F0, W, held = _remedy_inputs(
            self.estimator.inertia_matrix, R, inv.x_e_dot, inv.terms, len(inv.phi_dot), tau_held
        )
        before = self.predictor.memory
        if self.predictor.correction_bandwidth > 0:
            F0 = F0 + rotate6(R, self.predictor.correction(reading, held, period))
        tau, F_used = self.solve_with_wrench_model(law, F0, W)
        if not all_finite(tau):
            self.predictor.set_memory(before)
            raise ValueError("non-finite torque: the sample is refused, the estimate kept")
        if adapt:
            self.estimator.update(
                R,
                inv.x_e_dot,
                inv.phi_dot,
                inv.H_e,
                inv.H_em,
                inv.ee_placement[:3, 3],
                reading,
                period,
            )
        return tau, F_used

    def step(
        self,
        state: RobotState,
        reference: TaskReference,
        wrench_sensor: np.ndarray | None = None,
        tau_held: np.ndarray | None = None,
        wrench_model: tuple[np.ndarray, np.ndarray] | None = None,
        adapt: bool = True,
    ) -> ControlStep:
        """One control period.

        Args:
            state: the robot state at t_k (as measured).
            reference: desired task pose/twist/acceleration at t_k.
            wrench_sensor: the wrist reading at t_k, sensor frame (``ee``: force, torque
                about its origin), before the tare; needed with force feedback.
            tau_held: the torque held when the wrench was read (the previous command); used
                by the wrench prediction.
            wrench_model: (F_at_zero, W) with the true wrench F = F_at_zero + W tau (world
                axes): the paper's ideal measurement, for analysis; replaces the two above.
            adapt: update the inertia estimate with this sample (False freezes it).

        Raises ValueError, with the controller's state (estimate, predictor) unchanged,
        when the inputs give a non-finite torque.
        """
        s = self.settings
        law = self.law(state, reference)
        if not s.force_feedback:
            tau, F_used = law.tau0, np.zeros(6)
        elif wrench_model is not None:
            tau, F_used = self.solve_with_wrench_model(law, *wrench_model)
        elif wrench_sensor is None:
            raise ValueError("force_feedback needs wrench_sensor")
        else:
            reading = np.asarray(wrench_sensor, dtype=float) - self.tare.offset
            if not all_finite(reading):
                raise ValueError(f"non-finite wrist reading {reading.tolist()}")
            if s.wrench_prediction:
                tau, F_used = self._predicted(law, reading, tau_held, adapt)
            else:
                F_used = s.force_feedback_gain * rotate6(law.inverted.R_world_ee, reading)
                tau = law.tau0 + law.B @ F_used
        if not all_finite(tau):
            raise ValueError("non-finite torque: check the state and the wrench")
        tau, saturated = _saturate(tau, self.robot.effort_limit)
        self.saturation_count += saturated
        return ControlStep(tau=tau, F_used=F_used, law=law, saturated=saturated)
