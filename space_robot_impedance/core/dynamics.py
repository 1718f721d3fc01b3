"""Operational-space dynamics of a free-floating robot, both ways of the paper's §IV.

* :func:`inverted_chain` — §IV-A, eqs (1)–(4): the equations of motion of the model
  rooted at the end-effector, generalized coordinates (x_e_dot, phi_dot).
* :func:`forward_chain` — §IV-B, eqs (5)–(11): the textbook model rooted at the base,
  generalized coordinates (x_b_dot, phi_dot), with the inversions the paper counts.

§IV-C states they are equal: H_e = Lambda_b (12), Hm_hat = Hm_star (13),
-H_e^-1 H_em = Jm_star (14), and -H_e^-1 c_e equals the drift of (9) (15).
``test/test_dynamics.py`` checks these at random states.

All quantities use the conventions of :mod:`.frames`: world-frame
twists (origin velocity, angular velocity) and wrenches (force, torque about the frame
origin). F_e is the wrench exerted *on* the end-effector.

References:
    S. Abiko, R. Lampariello, G. Hirzinger, "Impedance Control for a Free-Floating Robot
    in the Grasping of a Tumbling Target with Parameter Uncertainty", IROS 2006.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property

import numpy as np
import pinocchio as pin

from .frames import (
    block_rotation,
    root_bias_acceleration,
    root_velocity_to_pinocchio,
    rotation_matrix,
    twist_transform,
)
from .kernels import block, kernel, matmul, matvec, offsets, spd_inverse
from .kinematics import RelativeKinematics
from .model import FreeFloatingRobot, RobotState


@kernel
def _rotate_root(M: np.ndarray, c: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint-space mass matrix and bias from Pinocchio's root coordinates to world-frame
    ones, in place.

    Pinocchio's free-flyer velocity is local: ``v = T v_ours`` with T = diag(R^T, R^T, I).
    The kinetic energy gives ``M_ours = T^T M T``; the bias is the generalized force at zero
    world-frame acceleration, ``c_ours = T^T rnea(q, v, T_dot v_ours)`` (zero gravity; the
    bias acceleration is :func:`~.frames.root_bias_acceleration`). Only the root rows and
    columns rotate.
    """
    R6 = block_rotation(R)
    M[:6, :6] = matmul(matmul(R6, M[:6, :6]), R6.T)
    M[:6, 6:] = matmul(R6, M[:6, 6:])
    M[6:, :6] = M[:6, 6:].T
    c[:6] = matvec(R6, c[:6])
    return M, c


@kernel
def _eliminate_root(
    H_r: np.ndarray, H_rm: np.ndarray, H_m: np.ndarray, c_r: np.ndarray, c_m: np.ndarray
) -> tuple:
    """The unactuated root eliminated from ``[H_r H_rm; H_rm^T H_m] a + [c_r; c_m] = [F; tau]``
    at F = 0: the joints' reduced inertia and bias (the Schur complement) with the root's
    inverse and the products both chains reuse. Rooted at the end-effector it is Hm_hat and
    cm_hat of (2); at the base, Hm_star and cm_star of (5) (their equality is (13)).

    Returns (H_r^-1, H_r^-1 H_rm, H_r^-1 c_r, H_m - H_rm^T H_r^-1 H_rm, c_m - H_rm^T H_r^-1 c_r,
    and the inverse of the reduced inertia).
    """
    H_r_inv = spd_inverse(H_r)
    Hr_inv_Hrm = matmul(H_r_inv, H_rm)
    Hr_inv_cr = matvec(H_r_inv, c_r)
    Hm_reduced = H_m - matmul(H_rm.T, Hr_inv_Hrm)
    cm_reduced = c_m - matvec(H_rm.T, Hr_inv_cr)
    return H_r_inv, Hr_inv_Hrm, Hr_inv_cr, Hm_reduced, cm_reduced, spd_inverse(Hm_reduced)


@kernel
def _ee_from_base(
    base_orientation: np.ndarray,
    base_position: np.ndarray,
    base_twist: np.ndarray,
    placement_base_ee: np.ndarray,
    relative_twist: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The end-effector's (4, 4) placement and twist x_e_dot in ``world`` from the base
    state and the arm's relative kinematics (:func:`~.kinematics.relative_kinematics`)."""
    R_world_base = rotation_matrix(base_orientation)
    r_be = matvec(R_world_base, placement_base_ee[:3, 3])  # base origin -> ee, world axes
    placement = np.eye(4)
    placement[:3, :3] = matmul(R_world_base, placement_base_ee[:3, :3])
    placement[:3, 3] = base_position + r_be
    w_b = base_twist[3:]
    x_e_dot = np.empty(6)
    x_e_dot[:3] = base_twist[:3] + np.cross(w_b, r_be) + matvec(R_world_base, relative_twist[:3])
    x_e_dot[3:] = w_b + matvec(R_world_base, relative_twist[3:])
    return placement, x_e_dot


@kernel
def _inverted_coordinates(
    R_world_ee: np.ndarray, x_e_dot: np.ndarray, phi: np.ndarray, phi_dot: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inverted model's (q, v) and the bias acceleration of
    :func:`~.frames.root_bias_acceleration`, at the end-effector's orientation and twist.

    The root of q is the identity: without gravity, a free-flyer's mass matrix and bias in
    its own axes do not depend on where it is, and :func:`_inverted_terms` rotates them.
    """
    n = len(phi)
    q = np.zeros(7 + n)
    q[6] = 1.0
    q[7:] = phi[::-1]
    v = np.empty(6 + n)
    v[:3] = matvec(R_world_ee.T, x_e_dot[:3])
    v[3:6] = matvec(R_world_ee.T, x_e_dot[3:])
    v[6:] = phi_dot[::-1]
    return q, v, root_bias_acceleration(v)


@kernel
def _inverted_coordinates_from_base(
    base_orientation: np.ndarray,
    base_position: np.ndarray,
    base_twist: np.ndarray,
    placement_base_ee: np.ndarray,
    relative_twist: np.ndarray,
    phi: np.ndarray,
    phi_dot: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_ee_from_base`'s placement and twist, then :func:`_inverted_coordinates`'
    (q, v, bias acceleration), in one compiled call."""
    placement, x_e_dot = _ee_from_base(
        base_orientation, base_position, base_twist, placement_base_ee, relative_twist
    )
    q, v, a_bias = _inverted_coordinates(placement[:3, :3], x_e_dot, phi, phi_dot)
    return placement, x_e_dot, q, v, a_bias


#: the blocks of the inverted chain, in the order of their packed buffer
INVERTED_TERMS = (
    "H_e", "H_em", "H_m", "c_e", "c_m", "H_e_inv", "He_inv_Hem", "Hm_hat", "cm_hat",
    "Hm_hat_inv", "d", "G",
)  # fmt: skip


@kernel
def _inverted_offsets(n: int) -> np.ndarray:
    """Where each block of :data:`INVERTED_TERMS` starts in the packed buffer (n joints)."""
    return offsets(np.array([36, 6 * n, n * n, 6, n, 36, 6 * n, n * n, n, n * n, 6, 36]))


@kernel
def inverted_views(terms: np.ndarray, n: int) -> tuple:
    """The blocks of :data:`INVERTED_TERMS`, views of the packed buffer."""
    o = _inverted_offsets(n)
    return (
        block(terms, o, 0, 6, 6), block(terms, o, 1, 6, n), block(terms, o, 2, n, n),
        terms[o[3] : o[4]], terms[o[4] : o[5]], block(terms, o, 5, 6, 6),
        block(terms, o, 6, 6, n), block(terms, o, 7, n, n), terms[o[8] : o[9]],
        block(terms, o, 9, n, n), terms[o[10] : o[11]], block(terms, o, 11, 6, 6),
    )  # fmt: skip


@kernel
def _inverted_terms(M: np.ndarray, c: np.ndarray, R_world_ee: np.ndarray) -> np.ndarray:
    """The blocks of (1) in world root coordinates, with the joints put back base to tip,
    and what (2)-(4) need, packed in one buffer (:func:`inverted_views` unpacks it)."""
    n = M.shape[0] - 6
    M, c = _rotate_root(M, c, R_world_ee)
    terms = np.empty(_inverted_offsets(n)[-1])
    H_e, H_em, H_m, c_e, c_m, H_e_inv, He_inv_Hem, Hm_hat, cm_hat, Hm_hat_inv, d, G = (
        inverted_views(terms, n)
    )
    H_e[:] = M[:6, :6]
    H_em[:] = M[:6, 6:][:, ::-1]
    H_m[:] = M[6:, 6:][::-1, ::-1]
    c_e[:], c_m[:] = c[:6], c[6:][::-1]
    (
        H_e_inv[:], He_inv_Hem[:], He_inv_ce, Hm_hat[:], cm_hat[:], Hm_hat_inv[:]
    ) = _eliminate_root(H_e, H_em, H_m, c_e, c_m)  # fmt: skip
    d[:] = matvec(He_inv_Hem, matvec(Hm_hat_inv, cm_hat)) - He_inv_ce
    G[:] = H_e_inv + matmul(matmul(He_inv_Hem, Hm_hat_inv), He_inv_Hem.T)
    return terms


class _PackedTerms:
    """What the two chains share: their blocks (``TERMS``, in order) are one buffer,
    ``terms``, that one kernel filled (a compiled call costs a boxed array per result). Each
    block is an attribute of its name, a view of the buffer; the buffer is unpacked on the
    first access (by ``unpack``, the kernel that slices it), and the controller's kernels
    read it as it is."""

    TERMS: tuple[str, ...] = ()
    terms: np.ndarray
    phi_dot: np.ndarray

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        for index, name in enumerate(cls.TERMS):
            setattr(cls, name, property(lambda chain, index=index: chain.views[index]))

    @cached_property
    def views(self) -> tuple[np.ndarray, ...]:
        """The blocks of ``TERMS`` in that order."""
        return self.unpack(self.terms, len(self.phi_dot))


class InvertedChain(_PackedTerms):
    """Eqs (1)–(4): the dynamics of the model rooted at the end-effector.

    (1)  [H_e  H_em; H_em^T  H_m] [x_e_ddot; phi_ddot] + [c_e; c_m] = [F_e; tau]   (F_b = 0)
    (2)  Hm_hat phi_ddot + cm_hat = tau - H_em^T H_e^-1 F_e
    (3)  H_e x_e_ddot + c_e = -H_em phi_ddot + F_e
    (4)  x_e_ddot = -H_e^-1 H_em Hm_hat^-1 tau + H_e^-1 (I + H_em Hm_hat^-1 H_em^T H_e^-1) F_e + d

    Attributes (n joints):
        H_e: (6, 6) inertia of the whole robot seen at the end-effector.
        H_em: (6, n) coupling inertia; H_m: (n, n) arm inertia.
        c_e: (6,), c_m: (n,) velocity-dependent terms.
        Hm_hat, cm_hat: (n, n), (n,) reduced joint-space inertia and bias of (2).
        H_e_inv, Hm_hat_inv: their inverses (both symmetric positive definite); what (2)–(4)
            need is computed once from them.
        He_inv_Hem: H_e^-1 H_em; its negative is the generalized Jacobian (eq 14), its
            transpose H_em^T H_e^-1 the wrench term of (2).
        d: (6,) -H_e^-1 c_e + H_e^-1 H_em Hm_hat^-1 cm_hat, Coriolis/centrifugal term of (4).
        x_e_dot: (6,) end-effector twist; phi_dot: (n,) joint rates.
        ee_placement, ee_pose: (4, 4) placement and pose (SE3) of the end-effector in
            ``world`` (the root of this chain); R_world_ee its rotation.
        G: (6, 6) H_e^-1 (I + H_em Hm_hat^-1 H_em^T H_e^-1), the map F_e -> x_e_ddot of (4);
            it equals Lambda^-1 + Lambda_b^-1 of (11) (the inverse of the extended
            generalized inertia tensor).
        Jm_hat (computed when asked): (6, n) J_m - J_e H_e^-1 H_em, the generalized Jacobian
            of the *base* in this chain; it maps a base wrench F_b into (2) (the paper prints
            ``Jm_hat F_b`` for ``Jm_hat^T F_b``).
        terms: the blocks above (H_e ... G, :data:`INVERTED_TERMS`) packed in one buffer,
            which the controller's kernels read (:func:`inverted_views`).
    """

    def __init__(
        self,
        M: np.ndarray,
        c: np.ndarray,
        x_e_dot: np.ndarray,
        phi_dot: np.ndarray,
        ee_placement: np.ndarray,
        base_jacobian: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> None:
        """From Pinocchio's mass matrix and bias of the inverted model (free-flyer in its
        local axes, joints tip to base; the paper's phi runs base to tip) at the
        end-effector's (4, 4) placement in ``world``; ``base_jacobian`` gives (J_e, J_m)
        for Jm_hat."""
        self.R_world_ee = ee_placement[:3, :3]
        self.terms = _inverted_terms(M, c, self.R_world_ee)
        self.x_e_dot, self.phi_dot, self.ee_placement = x_e_dot, phi_dot, ee_placement
        self._base_jacobian = base_jacobian

    @cached_property
    def ee_pose(self) -> pin.SE3:
        return pin.SE3(self.ee_placement)

    TERMS = INVERTED_TERMS
    unpack = staticmethod(inverted_views)

    @property
    def momentum(self) -> np.ndarray:
        """Eq (7): total linear momentum and angular momentum about the end-effector origin."""
        return self.H_e @ self.x_e_dot + self.H_em @ self.phi_dot

    @property
    def generalized_jacobian(self) -> np.ndarray:
        """-H_e^-1 H_em, equal to Jm_star (eq 14)."""
        return -self.He_inv_Hem

    @cached_property
    def Jm_hat(self) -> np.ndarray:
        if self._base_jacobian is None:
            raise ValueError("this InvertedChain was built without the base Jacobian")
        J_e, J_m = self._base_jacobian()
        return J_m - J_e @ self.He_inv_Hem

    def ee_acceleration(self, tau: np.ndarray, F_e: np.ndarray) -> np.ndarray:
        """Eq (4): x_e_ddot from joint torques and the wrench on the end-effector."""
        phi_ddot = self.joint_acceleration(tau, F_e)
        return self.H_e_inv @ (F_e - self.c_e - self.H_em @ phi_ddot)

    def joint_acceleration(self, tau: np.ndarray, F_e: np.ndarray) -> np.ndarray:
        """Eq (2) solved for phi_ddot."""
        return self.Hm_hat_inv @ (tau - self.cm_hat - self.He_inv_Hem.T @ F_e)


def inverted_chain(
    robot: FreeFloatingRobot, state: RobotState, kin: RelativeKinematics | None = None
) -> InvertedChain:
    """Eqs (1)–(4) at ``state``: the inverted chain, from the Pinocchio model rooted at the
    end-effector.

    Parameters
    ----------
    robot : FreeFloatingRobot
        The chaser (no target inside).
    state : RobotState
        Base pose and twist (world), joint angles [rad] and rates [rad/s].
    kin : RelativeKinematics, optional
        The arm's relative kinematics at ``state`` when the caller has it (the base-frame
        law); else one kinematics pass here gives the end-effector's placement and twist.

    Returns
    -------
    InvertedChain
        H_e, H_em, H_m, c_e, c_m, Hm_hat, cm_hat, Jm_hat, d; ``ee_acceleration`` is (4) and
        ``joint_acceleration`` (2), world axes about the ee origin.
    """
    model, data = robot.inverted_model, robot.inverted_data
    phi, phi_dot = state.joint_positions, state.joint_velocities
    if kin is None:
        placement, x_e_dot = robot.ee_placement_twist(state)
        q, v, a_bias = _inverted_coordinates(placement[:3, :3], x_e_dot, phi, phi_dot)
    else:
        placement, x_e_dot, q, v, a_bias = _inverted_coordinates_from_base(
            state.base_orientation,
            state.base_position,
            state.base_twist,
            kin.placement,
            kin.twist,
            phi,
            phi_dot,
        )
    M = pin.crba(model, data, q)  # the full symmetric matrix (Pinocchio >= 3)
    c = pin.rnea(model, data, q, v, a_bias)

    def base_jacobian() -> tuple[np.ndarray, np.ndarray]:
        """(J_e, J_m) of x_b_dot = J_e x_e_dot + J_m phi_dot in this chain."""
        q_inv = robot.inverted_configuration(state)[0]
        pin.computeJointJacobians(model, data, q_inv)
        pin.updateFramePlacements(model, data)
        J_base = pin.getFrameJacobian(model, data, robot.base_frame_id, pin.LOCAL_WORLD_ALIGNED)
        J_e = twist_transform(data.oMf[robot.base_frame_id].translation - q_inv[:3])
        return J_e, J_base[:, 6:][:, ::-1]

    return InvertedChain(M, c, x_e_dot, np.array(phi_dot), placement, base_jacobian)


#: the blocks of the forward chain, in the order of their packed buffer
FORWARD_TERMS = (
    "H_b", "H_bm", "H_m", "c_b", "c_m", "H_b_inv", "Hm_star", "cm_star", "Hm_star_inv",
    "J_b", "Jm_star", "Lambda_b_inv", "Lambda_inv", "mu",
)  # fmt: skip


@kernel
def _forward_offsets(n: int) -> np.ndarray:
    """Where each block of :data:`FORWARD_TERMS` starts in the packed buffer (n joints)."""
    return offsets(np.array([36, 6 * n, n * n, 6, n, 36, n * n, n, n * n, 36, 6 * n, 36, 36, 6]))


@kernel
def forward_views(terms: np.ndarray, n: int) -> tuple:
    """The blocks of :data:`FORWARD_TERMS`, views of the packed buffer."""
    o = _forward_offsets(n)
    return (
        block(terms, o, 0, 6, 6), block(terms, o, 1, 6, n), block(terms, o, 2, n, n),
        terms[o[3] : o[4]], terms[o[4] : o[5]], block(terms, o, 5, 6, 6),
        block(terms, o, 6, n, n), terms[o[7] : o[8]], block(terms, o, 8, n, n),
        block(terms, o, 9, 6, 6), block(terms, o, 10, 6, n), block(terms, o, 11, 6, 6),
        block(terms, o, 12, 6, 6), terms[o[13] : o[14]],
    )  # fmt: skip


@kernel
def _forward_terms(
    M: np.ndarray,
    c: np.ndarray,
    R_world_base: np.ndarray,
    J_m: np.ndarray,
    ee_drift: np.ndarray,
    r_be: np.ndarray,
) -> np.ndarray:
    """The blocks of the base-rooted dynamics in world root coordinates and what (5), (8),
    (9) and (11) need, packed in one buffer (:func:`forward_views` unpacks it)."""
    n = M.shape[0] - 6
    M, c = _rotate_root(M, c, R_world_base)
    terms = np.empty(_forward_offsets(n)[-1])
    (
        H_b, H_bm, H_m, c_b, c_m, H_b_inv, Hm_star, cm_star, Hm_star_inv,
        J_b, Jm_star, Lambda_b_inv, Lambda_inv, mu,
    ) = forward_views(terms, n)  # fmt: skip
    H_b[:], H_bm[:], H_m[:] = M[:6, :6], M[:6, 6:], M[6:, 6:]
    c_b[:], c_m[:] = c[:6], c[6:]
    H_b_inv[:], Hb_inv_Hbm, Hb_inv_cb, Hm_star[:], cm_star[:], Hm_star_inv[:] = _eliminate_root(
        H_b, H_bm, H_m, c_b, c_m
    )
    J_b[:] = twist_transform(r_be)
    Jm_star[:] = J_m - matmul(J_b, Hb_inv_Hbm)
    Lambda_b_inv[:] = matmul(matmul(J_b, H_b_inv), J_b.T)
    Lambda_inv[:] = matmul(matmul(Jm_star, Hm_star_inv), Jm_star.T)
    # Jm_star_dot phi_dot + d/dt(Lambda_b^-1) [P; L] + Lambda_b^-1 [0; -v_e x P] is the
    # rate of (9) at phi_ddot = 0, F_e = 0: the end-effector drift with the base moving
    # under its own bias, x_b_ddot = -H_b^-1 c_b.
    drift = ee_drift - matvec(J_b, Hb_inv_cb)
    mu[:] = drift - matvec(Jm_star, matvec(Hm_star_inv, cm_star))
    return terms


class ForwardChain(_PackedTerms):
    """Eqs (5)–(11): the textbook dynamics of the model rooted at the base.

    (5)  Hm_star phi_ddot + cm_star = tau + Jm_star^T F_e
    (6)  [P_0; L_0] = H_b x_b_dot + H_bm phi_dot
    (8)  [P_0; L_0] = J_b^T [P; L]
    (9)  x_e_dot = Jm_star phi_dot + Lambda_b^-1 [P; L]
    (11) x_e_ddot = Jm_star Hm_star^-1 tau + (Lambda^-1 + Lambda_b^-1) F_e + mu

    Misprints of the paper fixed here: in (5) Hm_star is n x n and Jm_star 6 x n; in (15)
    the first term is Jm_star_dot phi_dot. In (10), differentiating (9) also gives
    ``Lambda_b^-1 [0; -v_e x P]``, because the angular momentum L is taken about the
    *moving* end-effector origin; it vanishes for P = 0 (the paper's scenario) and is
    part of ``mu`` here, so (11) is exact for any momentum.

    Attributes (n joints):
        H_b: (6, 6), H_bm: (6, n), H_m: (n, n) blocks of the joint-space inertia.
        c_b: (6,), c_m: (n,) velocity-dependent terms of the base and the joints.
        Hm_star, cm_star: (n, n), (n,) generalized inertia and bias of (5).
        H_b_inv, Hm_star_inv: their inverses (symmetric positive definite).
        J_m: (6, n) end-effector Jacobian of the joints with the base held still.
        Jm_star: (6, n) generalized Jacobian J_m - J_b H_b^-1 H_bm.
        J_b: (6, 6) eq (8), [[E, -r_be x], [0, E]].
        Lambda_b_inv: (6, 6) J_b H_b^-1 J_b^T; Lambda_inv: Jm_star Hm_star^-1 Jm_star^T:
            what (9) and (11) use. Their inverses ``Lambda_b`` (the base inertia projected on
            the end-effector) and ``Lambda`` are computed when asked; Lambda exists for
            n >= 6 only, so (11) needs an arm that spans the 6-D task, while (4) does not.
        mu: (6,) Coriolis/centrifugal term of (11).
        x_b_dot: (6,) base twist; phi_dot: (n,) joint rates.
        terms: the blocks above (H_b ... mu, :data:`FORWARD_TERMS`) packed in one buffer.
    """

    def __init__(
        self,
        M: np.ndarray,
        c: np.ndarray,
        R_world_base: np.ndarray,
        J_m: np.ndarray,
        ee_drift: np.ndarray,
        r_be: np.ndarray,
        x_b_dot: np.ndarray,
        phi_dot: np.ndarray,
    ) -> None:
        """From Pinocchio's mass matrix and bias of the base-rooted model (free-flyer in its
        local axes) at the base orientation R_world_base, the joints' end-effector Jacobian
        J_m, its classical acceleration at zero world-frame q_ddot ``ee_drift``, and r_be,
        the base-to-end-effector vector (world)."""
        self.terms = _forward_terms(M, c, R_world_base, J_m, ee_drift, r_be)
        self.J_m, self.x_b_dot, self.phi_dot = J_m, x_b_dot, phi_dot

    TERMS = FORWARD_TERMS
    unpack = staticmethod(forward_views)

    @cached_property
    def Lambda_b(self) -> np.ndarray:
        return spd_inverse(self.Lambda_b_inv)

    @cached_property
    def Lambda(self) -> np.ndarray:
        return spd_inverse(self.Lambda_inv)

    @property
    def momentum_about_base(self) -> np.ndarray:
        """Eq (6): [P_0; L_0], angular momentum about the base origin."""
        return self.H_b @ self.x_b_dot + self.H_bm @ self.phi_dot

    @property
    def momentum_about_ee(self) -> np.ndarray:
        """[P; L] of eq (7), from (8): J_b^T [P; L] = [P_0; L_0]."""
        return np.linalg.solve(self.J_b.T, self.momentum_about_base)

    @property
    def x_e_dot(self) -> np.ndarray:
        """Eq (9)."""
        return self.Jm_star @ self.phi_dot + self.Lambda_b_inv @ self.momentum_about_ee

    def ee_acceleration(self, tau: np.ndarray, F_e: np.ndarray) -> np.ndarray:
        """Eq (11): x_e_ddot from joint torques and the wrench on the end-effector."""
        return (
            self.Jm_star @ (self.Hm_star_inv @ tau)
            + (self.Lambda_inv + self.Lambda_b_inv) @ F_e
            + self.mu
        )

    def joint_acceleration(self, tau: np.ndarray, F_e: np.ndarray) -> np.ndarray:
        """Eq (5) solved for phi_ddot."""
        return self.Hm_star_inv @ (tau + self.Jm_star.T @ F_e - self.cm_star)


def forward_chain(robot: FreeFloatingRobot, state: RobotState) -> ForwardChain:
    """Eqs (5)–(11) at ``state``: the forward chain, from the Pinocchio model rooted at the base.

    Parameters
    ----------
    robot : FreeFloatingRobot
        The chaser (no target inside).
    state : RobotState
        Base pose and twist (world), joint angles [rad] and rates [rad/s].

    Returns
    -------
    ForwardChain
        H_b, H_bm, H_m, c_b, c_m, the generalized Jacobian Jm_star, Lambda, Lambda_b, mu and
        the end-effector acceleration of (11), world axes about the ee origin.
    """
    model, data = robot.model, robot.data
    R_world_base = state.R_world_base
    q = robot.q_forward(state)
    v = root_velocity_to_pinocchio(R_world_base, state.base_twist, state.joint_velocities)
    a_bias = root_bias_acceleration(v)
    M = pin.crba(model, data, q)  # the full symmetric matrix (Pinocchio >= 3)
    c = pin.rnea(model, data, q, v, a_bias)
    # end-effector twist Jacobian and the classical acceleration at zero world-frame q_ddot,
    # from one kinematics pass (the Jacobians from its placements)
    pin.forwardKinematics(model, data, q, v, a_bias)
    pin.computeJointJacobians(model, data)
    oMe = pin.updateFramePlacement(model, data, robot.ee_frame_id)
    J_m = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:, 6:]
    ee_drift = pin.getFrameClassicalAcceleration(
        model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
    ).vector
    return ForwardChain(
        M,
        c,
        R_world_base,
        J_m,
        ee_drift,
        oMe.translation - state.base_position,
        np.array(state.base_twist),
        np.array(state.joint_velocities),
    )
