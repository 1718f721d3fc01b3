"""Runge–Kutta on the configuration Lie group of a Pinocchio model."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

Acceleration = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


def rkmk4_step(
    model: pin.Model, q0: np.ndarray, v0: np.ndarray, acceleration: Acceleration, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step on the Lie group (Runge–Kutta–Munthe-Kaas).

    The configuration is written ``q = integrate(q0, theta)``; ``theta`` and ``v`` live in
    one vector space, where RK4 applies unchanged, with ``theta_dot = J(theta)^-1 v`` and
    ``J = dIntegrate/dtheta``. The free-flyer stays on SE(3) (no quaternion drift) and the
    method keeps its fourth order.

    Args:
        model: Pinocchio model (its ``integrate``/``dIntegrate`` define the group).
        q0, v0: configuration (nq,) and velocity (nv,) at the start of the step.
        acceleration: ``a(q, v, offset)`` with ``offset`` the stage's time since the step's
            start (0, h/2, h/2, h), e.g. ABA under constant torques (offset unused).
        h: step [s]; negative steps integrate backwards.
    """

    def rates(theta: np.ndarray, v: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
        q = pin.integrate(model, q0, theta)
        J = pin.dIntegrate(model, q0, theta, pin.ArgumentPosition.ARG1)
        return np.linalg.solve(J, v), acceleration(q, v, offset)

    k1 = (v0, acceleration(q0, v0, 0.0))
    k2 = rates(0.5 * h * k1[0], v0 + 0.5 * h * k1[1], 0.5 * h)
    k3 = rates(0.5 * h * k2[0], v0 + 0.5 * h * k2[1], 0.5 * h)
    k4 = rates(h * k3[0], v0 + h * k3[1], h)
    theta = h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    v = v0 + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    return pin.integrate(model, q0, theta), v
