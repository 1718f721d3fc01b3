"""Runge–Kutta on the configuration Lie group of a Pinocchio model."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .kernels import all_finite, kernel, solve_vector

Acceleration = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


def rkmk4_step(
    model: pin.Model, q0: np.ndarray, v0: np.ndarray, acceleration: Acceleration, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step on the Lie group (Runge–Kutta–Munthe-Kaas).

    The configuration is written ``q = integrate(q0, theta)``; ``theta`` and ``v`` live in
    one vector space, where RK4 applies unchanged, with ``theta_dot = J(theta)^-1 v`` and
    ``J = dIntegrate/dtheta``: SE(3)'s right Jacobian of exp (``Jexp6``) for a free-flyer root,
    the identity for joints whose configuration is their angle, so only a 6x6 system is
    solved (``Jlog6(exp6(theta))`` would avoid even that, but Pinocchio's small-angle branch
    loses 1e-10 of it at a 1 ms step's angles). The free-flyer stays on SE(3) (no quaternion
    drift) and the method keeps its fourth order.

    Args:
        model: Pinocchio model with a free-flyer root and one-angle joints (nq = nv + 1).
        q0, v0: configuration (nq,) and velocity (nv,) at the start of the step.
        acceleration: ``a(q, v, offset)`` with ``offset`` the stage's time since the step's
            start (0, h/2, h/2, h), e.g. ABA under constant torques (offset unused).
        h: step [s]; negative steps integrate backwards.

    Raises numpy.linalg.LinAlgError when a stage's dexp is singular.
    """

    if model.nq != model.nv + 1:
        raise ValueError(
            f"rkmk4_step: a free-flyer root and one-angle joints expected (nq = nv + 1), "
            f"got nq = {model.nq}, nv = {model.nv}"
        )

    def rates(theta: np.ndarray, v: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
        q = pin.integrate(model, q0, theta)
        theta_dot = _theta_rate(pin.Jexp6(theta[:6]), v)
        if theta_dot is None:  # as numpy.linalg.solve: a singular dexp (|rotation| = 2 pi k)
            raise np.linalg.LinAlgError(f"singular dexp at theta = {theta[:6].tolist()}")
        return theta_dot, acceleration(q, v, offset)

    k1 = (v0, acceleration(q0, v0, 0.0))
    k2 = rates(*_stage(0.5 * h, k1, v0), 0.5 * h)
    k3 = rates(*_stage(0.5 * h, k2, v0), 0.5 * h)
    k4 = rates(*_stage(h, k3, v0), h)
    theta, v = _combine(h, k1, k2, k3, k4, v0)
    return pin.integrate(model, q0, theta), v


@kernel
def _theta_rate(J_exp: np.ndarray, v: np.ndarray) -> np.ndarray | None:
    """theta_dot = J^-1 v: the free-flyer's 6 rows through dexp, the joints' as they are;
    None when the solve is not finite for a finite v."""
    theta_dot = v.copy()
    theta_dot[:6] = solve_vector(J_exp, v[:6])
    if not all_finite(theta_dot[:6]) and all_finite(v[:6]):
        return None
    return theta_dot


@kernel
def _stage(step: float, k: tuple, v0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A stage's (theta, v) from the previous stage's rates."""
    return step * k[0], v0 + step * k[1]


@kernel
def _combine(h: float, k1: tuple, k2: tuple, k3: tuple, k4: tuple, v0: np.ndarray) -> tuple:
    """RK4's weighted sum of the stages: (theta, v) at the end of the step."""
    theta = h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    return theta, v0 + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
