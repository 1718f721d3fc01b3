"""Runge–Kutta on the configuration Lie group of a Pinocchio model."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .kernels import all_finite, kernel, solve_vector

Acceleration = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


def rkmk4_step(
    model: pin.Model,
    q0: np.ndarray,
    v0: np.ndarray,
    acceleration: Acceleration,
    h: float,
    a0: np.ndarray | None = None,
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
        a0: ``acceleration(q0, v0, 0.0)`` when the caller has it already.

    Raises numpy.linalg.LinAlgError when a stage's dexp is singular.
    """

    if model.nq != model.nv + 1:
        raise ValueError(
            f"rkmk4_step: a free-flyer root and one-angle joints expected (nq = nv + 1), "
            f"got nq = {model.nq}, nv = {model.nv}"
        )

    sums = np.empty((2, model.nv))  # RK4's k1 + 2 k2 + 2 k3 + k4, for theta and v
    if a0 is None:
        a0 = acceleration(q0, v0, 0.0)
    theta, v = _first_stage(0.5 * h, v0, a0, sums)
    # (offset of the stage, its weight in the sums, the step to the next stage or the end)
    for offset, weight, step, last in (
        (0.5 * h, 2.0, 0.5 * h, False),
        (0.5 * h, 2.0, h, False),
        (h, 1.0, h, True),
    ):
        a = acceleration(pin.integrate(model, q0, theta), v, offset)
        stage = _next_stage(weight, step, last, pin.Jexp6(theta[:6]), v, a, v0, sums)
        if stage is None:  # as numpy.linalg.solve: a singular dexp (|rotation| = 2 pi k)
            raise np.linalg.LinAlgError("singular dexp: the base rotated 2 pi in one step")
        theta, v = stage
    return pin.integrate(model, q0, theta), v


@kernel
def _first_stage(
    step: float, v0: np.ndarray, a0: np.ndarray, sums: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Stage 2's (theta, v) from k1 = (v0, a0) (dexp is the identity at theta = 0), and the
    sums started with k1."""
    sums[0] = v0
    sums[1] = a0
    return step * v0, v0 + step * a0


@kernel
def _next_stage(
    weight: float,
    step: float,
    last: bool,
    J_exp: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    v0: np.ndarray,
    sums: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """A stage's rates k = (theta_dot, a), theta_dot = J^-1 v (the free-flyer's 6 rows through
    dexp, the joints' as they are), added to the sums with ``weight``; then the next stage's
    (theta, v) = (step theta_dot, v0 + step a), or after the ``last`` stage the step's
    (step / 6 sums[0], v0 + step / 6 sums[1]). None when the solve is not finite for a
    finite v."""
    theta_dot = v.copy()
    theta_dot[:6] = solve_vector(J_exp, v[:6])
    if not all_finite(theta_dot[:6]) and all_finite(v[:6]):
        return None
    sums[0] = sums[0] + weight * theta_dot
    sums[1] = sums[1] + weight * a
    if last:
        return step / 6.0 * sums[0], v0 + step / 6.0 * sums[1]
    return step * theta_dot, v0 + step * a
