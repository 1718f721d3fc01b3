"""Online estimate of the grasped body's inertia from the wrist sensor (the causal-sensor
remedy, docs/design.md "Remedies").

The target is rigid on the end-effector, so in ``ee`` axes its ten inertial parameters
pi = (m, m c, I_o) are constant and the Newton–Euler wrench is linear in them:
``w_on_target = Y(v, a) pi`` (Pinocchio's ``bodyRegressor``; v, a the spatial velocity and
acceleration of the ``ee`` frame in ``ee`` axes). The sensor reads ``-w_on_target``, and the
end-effector acceleration at the sampling instant follows from the robot model alone, eq
(4), with the torque that was held and the wrench that was read. A regularized least
squares over all samples gives pi; the prior (e.g. the planner's estimate, Table II) only
fixes the directions the motion has not excited yet. Nothing here uses the true target.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .frames import rotate6


def _spatial_in_ee(
    R_world_ee: np.ndarray, twist: np.ndarray, twist_rate: np.ndarray
) -> tuple[pin.Motion, pin.Motion]:
    """(spatial velocity, spatial acceleration) of the ee frame in ee axes from world-frame
    twist (origin velocity, angular velocity) and its time derivative."""
    twist_ee, rate_ee = rotate6(R_world_ee.T, twist), rotate6(R_world_ee.T, twist_rate)
    v_lin, omega = twist_ee[:3], twist_ee[3:]
    return pin.Motion(twist_ee), pin.Motion(rate_ee[:3] - np.cross(omega, v_lin), rate_ee[3:])


class GraspedInertiaEstimator:
    """Least-squares estimate of the grasped body's inertia, in ``ee`` axes.

    Args:
        prior: spatial inertia of the prior guess in the ``ee`` frame.
        prior_weight: weight of the prior against one sample's squared wrench error
            (units: the squared units of the regressor); 0 for none.
    """

    def __init__(self, prior: pin.Inertia, prior_weight: float = 1.0) -> None:
        if not (np.isfinite(prior_weight) and prior_weight >= 0):
            raise ValueError(f"prior_weight must be finite and >= 0, got {prior_weight!r}")
        self.prior = np.asarray(prior.toDynamicParameters(), dtype=float)
        self.prior_weight = float(prior_weight)
        self.reset()

    def reset(self) -> None:
        self._normal = self.prior_weight * np.eye(10)
        self._rhs = self.prior_weight * self.prior
        self.parameters = self.prior.copy()
        self.samples = 0

    def snapshot(self) -> tuple:
        """The estimate's state, for :meth:`restore`."""
        return self._normal.copy(), self._rhs.copy(), self.parameters.copy(), self.samples

    def restore(self, snapshot: tuple) -> None:
        normal, rhs, parameters, self.samples = snapshot
        self._normal, self._rhs, self.parameters = normal.copy(), rhs.copy(), parameters.copy()

    def update(
        self,
        R_world_ee: np.ndarray,
        twist: np.ndarray,
        twist_rate: np.ndarray,
        wrench_on_ee: np.ndarray,
    ) -> None:
        """Add one sample: ee twist and its rate (world) and the wrench the body exerts on
        the ee (world axes, about the ee origin), all at the same instant.

        Raises ValueError, with the estimate unchanged, for a non-finite sample or one that
        would make the estimate non-finite: a bad sample never poisons the ones after it.
        """
        v, a = _spatial_in_ee(R_world_ee, twist, twist_rate)
        Y = pin.bodyRegressor(v, a)
        on_body = -rotate6(R_world_ee.T, wrench_on_ee)
        if not (np.all(np.isfinite(Y)) and np.all(np.isfinite(on_body))):
            raise ValueError("inertia estimator: non-finite sample refused")
        normal, rhs = self._normal + Y.T @ Y, self._rhs + Y.T @ on_body
        parameters = np.linalg.solve(normal, rhs)
        if not np.all(np.isfinite(parameters)):
            raise ValueError("inertia estimator: sample refused, it makes the estimate non-finite")
        self._normal, self._rhs, self.parameters = normal, rhs, parameters
        self.samples += 1

    def spatial_inertia_world(self, R_world_ee: np.ndarray) -> np.ndarray:
        """(6, 6) M with ``wrench_on_body = M twist_rate + (velocity terms)``, world axes,
        about the ee origin: the map a change of ee acceleration makes in the wrench."""
        zero = pin.Motion.Zero()
        M_ee = np.column_stack(
            [pin.bodyRegressor(zero, pin.Motion(unit)) @ self.parameters for unit in np.eye(6)]
        )
        return rotate6(R_world_ee, rotate6(R_world_ee, M_ee).T).T  # X M_ee X^T, X = diag(R, R)

    @property
    def mass(self) -> float:
        return float(self.parameters[0])
