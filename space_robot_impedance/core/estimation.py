"""Online estimate of the grasped body's inertia (the causal-sensor remedy, docs/design.md
"Remedies").

The target is rigid on the end-effector, so in ``ee`` axes its ten inertial parameters
pi = (m, m c, I_o) are constant and the Newton–Euler wrench is linear in them:
``w_on_target = Y(v, a) pi`` (Pinocchio's ``bodyRegressor``; v, a the spatial velocity and
acceleration of the ``ee`` frame in ``ee`` axes). The wrist sensor reads ``-w_on_target``.

Three choices keep the estimate usable with a real sensor:

* **No errors-in-variables.** The acceleration in Y comes from the joint encoders (the
  derivative of the filtered end-effector velocity), never from model (4) evaluated with the
  wrench sample being fitted: noise on both sides of a fit pulls the mass towards minus the
  arm's apparent mass at the end-effector, where I + M_hat G is singular.
* **Physically consistent.** The unknowns are Pinocchio's log-Cholesky parameters theta
  (``pin.LogCholeskyParameters``): every theta is a body with positive mass and a
  positive-definite inertia that satisfies the triangle inequalities. An extended Kalman
  filter on theta starts at the prior (``estimated_target``) with covariance
  ``prior_std^2 I`` and is held inside ``prior_bound`` prior standard deviations of it.
* **Only with excitation.** Both sides go through the same chain: the sensor's own low-pass
  and delay (what the controller knows of them), then a common low-pass of ``bandwidth``;
  the velocity is differentiated over windows of ``update_period``, and a window updates
  the estimate only when its acceleration exceeds ``excitation`` times the encoders'
  ``acceleration_std``; its weight is its effective variance (wrench noise plus the
  acceleration noise seen through the estimated inertia).

Nothing here uses the true target.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .frames import block_rotation
from .kernels import all_finite, kernel, matmul, matvec
from .sensor import DelayLine, FirstOrderLowPass

ITERATIONS = 3  # Gauss-Newton steps of the iterated EKF per window


def log_cholesky(inertia: pin.Inertia) -> np.ndarray:
    """theta of a physically consistent inertia: ``pin.LogCholeskyParameters(theta)`` gives
    it back. The pseudo-inertia J = U U^T with U upper triangular, U = e^alpha [[e^d1, s12,
    s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3], [0, 0, 0, 1]]."""
    J = inertia.toPseudoInertia().toMatrix()
    flip = np.eye(4)[::-1]
    U = flip @ np.linalg.cholesky(flip @ J @ flip) @ flip
    V = U / U[3, 3]
    return np.array(
        [np.log(U[3, 3]), *np.log(np.diag(V)[:3]), V[0, 1], V[1, 2], V[0, 2], *V[:3, 3]]
    )


@kernel
def spatial_inertia_world(I_ee: np.ndarray, R_world_ee: np.ndarray) -> np.ndarray:
    """(6, 6) M with ``wrench_on_body = M twist_rate + (velocity terms)``, world axes, about
    the ee origin, of a body of spatial inertia ``I_ee`` (ee axes, Pinocchio's
    ``Inertia.matrix()``): the map a change of ee acceleration makes in the wrench."""
    X = block_rotation(R_world_ee)
    return matmul(matmul(X, I_ee), X.T)


@kernel
def velocity_wrench_world(
    I_ee: np.ndarray, R_world_ee: np.ndarray, twist: np.ndarray
) -> np.ndarray:
    """The velocity terms b of ``wrench_on_body = M twist_rate + b`` (world axes, about the ee
    origin) at the ee twist (world: origin velocity, angular velocity): the Newton–Euler
    wrench ``I a + v x* (I v)`` at the body acceleration a = (-omega x v, 0) that a zero
    twist rate is, in ee axes (Pinocchio's ``Inertia * a + Inertia.vxiv(v)``)."""
    X = block_rotation(R_world_ee)
    v = matvec(X.T, twist)
    linear, angular = v[:3], v[3:]
    a = np.zeros(6)
    a[:3] = np.cross(linear, angular)
    h = matvec(I_ee, v)
    wrench = matvec(I_ee, a)
    wrench[:3] += np.cross(angular, h[:3])  # v x* h = (w x h_f, w x h_n + v x h_f)
    wrench[3:] += np.cross(angular, h[3:]) + np.cross(linear, h[:3])
    return matvec(X, wrench)


class GraspedInertiaEstimator:
    """Extended Kalman filter on the log-Cholesky parameters of the grasped body (``ee``).

    Args:
        prior: spatial inertia of the prior guess in the ``ee`` frame (Table II).
        prior_std: standard deviation of the prior in theta (alpha, d: logs, so 0.5 is a
            factor e of mass at 2 sigma; t, s: metres and ratios).
        prior_bound: theta is clipped to prior +- prior_bound * prior_std.
        wrench_std: (force [N], torque [N m]) standard deviation of a filtered sample.
        excitation: a window is used only when the end-effector's acceleration exceeds this
            many ``acceleration_std`` (norm of the normalized acceleration).
        bandwidth: [Hz] common low-pass of the velocity and the reading.
        update_period: [s] between updates: the window over which the velocity is
            differentiated and the wrench averaged.
        acceleration_std: (linear [m/s^2], angular [rad/s^2]) noise of that windowed rate
            from the encoders; weighs each window by its effective variance (the wrench
            error it makes through the estimated inertia).
        sensor_bandwidth, sensor_delay_periods: the wrist sensor's own low-pass [Hz] and
            delay [periods], applied to the velocity so that both sides are aligned.
    """

    def __init__(
        self,
        prior: pin.Inertia,
        prior_std: float = 0.5,
        prior_bound: float = 3.0,
        wrench_std: tuple[float, float] = (0.1, 0.005),
        excitation: float = 3.0,
        bandwidth: float = 0.5,
        update_period: float = 0.5,
        acceleration_std: tuple[float, float] = (3e-4, 3e-4),
        sensor_bandwidth: float = 0.0,
        sensor_delay_periods: int = 0,
    ) -> None:
        checks = {
            "prior_std": prior_std,
            "prior_bound": prior_bound,
            "wrench_std[0]": wrench_std[0],
            "wrench_std[1]": wrench_std[1],
            "bandwidth": bandwidth,
            "update_period": update_period,
            "acceleration_std[0]": acceleration_std[0],
            "acceleration_std[1]": acceleration_std[1],
        }
        for name, value in checks.items():
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"estimator.{name} = {value!r}: must be finite and > 0")
        if not (np.isfinite(excitation) and excitation >= 0):
            raise ValueError(f"estimator.excitation = {excitation!r}: must be finite and >= 0")
        self.theta_prior = log_cholesky(prior)
        self.prior_std, self.prior_bound = float(prior_std), float(prior_bound)
        self.noise_std = np.repeat(np.asarray(wrench_std, dtype=float), 3)
        self.acceleration_std = np.repeat(np.asarray(acceleration_std, dtype=float), 3)
        self.excitation, self.update_period = float(excitation), float(update_period)
        self._sensor = (FirstOrderLowPass(sensor_bandwidth), DelayLine(sensor_delay_periods))
        self._velocity_filter = FirstOrderLowPass(bandwidth)
        self._wrench_filter = FirstOrderLowPass(bandwidth)
        self.reset()

    def reset(self) -> None:
        self.theta = self.theta_prior.copy()
        self.covariance = self.prior_std**2 * np.eye(10)
        self.parameters = self._dynamic_parameters(self.theta)
        for stage in (*self._sensor, self._velocity_filter, self._wrench_filter):
            stage.reset()
        self._window_start: np.ndarray | None = None
        self._window_wrench, self._window_time = 0.0, 0.0
        self.samples = self.updates = 0

    @staticmethod
    def _dynamic_parameters(theta: np.ndarray) -> np.ndarray:
        return np.asarray(pin.LogCholeskyParameters(theta).toDynamicParameters(), dtype=float)

    def update(self, body_twist: np.ndarray, reading: np.ndarray, period: float) -> bool:
        """Add one control period's sample: the ee spatial velocity in ee axes (linear,
        angular) from the encoders, and the tared wrist reading (sensor frame). Returns
        whether the estimate was updated.

        Raises ValueError, with the estimate unchanged, for a non-finite sample: a bad
        sample never poisons the ones after it.
        """
        body_twist, reading = np.asarray(body_twist, float), np.asarray(reading, float)
        if not (all_finite(body_twist) and all_finite(reading)):
            raise ValueError("inertia estimator: non-finite sample refused")
        low_pass, delay = self._sensor
        velocity = self._velocity_filter(delay(low_pass(body_twist, period)), period).copy()
        wrench = self._wrench_filter(reading, period)
        self.samples += 1
        if self._window_start is None:
            self._window_start, self._window_wrench, self._window_time = velocity, 0.0, 0.0
            return False
        # over a window of update_period: the mean wrench against the velocity's mean rate
        # (a one-period difference of encoder rates is mostly noise)
        self._window_wrench = self._window_wrench + wrench * period
        self._window_time += period
        if self._window_time < self.update_period - 1e-12:
            return False
        start, span = self._window_start, self._window_time
        wrench = self._window_wrench / span
        self._window_start, self._window_wrench, self._window_time = velocity, 0.0, 0.0
        Y = pin.bodyRegressor(
            pin.Motion(0.5 * (velocity + start)), pin.Motion((velocity - start) / span)
        )
        acceleration = (velocity - start) / span
        if np.linalg.norm(acceleration / self.acceleration_std) < self.excitation:
            return False
        # iterated EKF: Gauss-Newton on the prior and this window (the map theta -> pi is
        # nonlinear, and a single linearization far from the optimum overshoots)
        M = self._inertia_matrix
        # effective variance: the acceleration's own noise seen through the estimated inertia
        R = np.diag(self.noise_std**2) + M @ np.diag(self.acceleration_std**2) @ M.T
        P, bound = self.covariance, self.prior_bound * self.prior_std
        theta = self.theta
        for _ in range(ITERATIONS):
            parameters = self._dynamic_parameters(theta)
            H = Y @ pin.LogCholeskyParameters(theta).calculateJacobian()
            K = np.linalg.solve(H @ P @ H.T + R, H @ P).T
            innovation = -wrench - Y @ parameters - H @ (self.theta - theta)
            theta = np.clip(
                self.theta + K @ innovation,
                self.theta_prior - bound,
                self.theta_prior + bound,
            )
        I_KH = np.eye(10) - K @ H
        covariance = I_KH @ P @ I_KH.T + K @ R @ K.T  # Joseph form
        parameters = self._dynamic_parameters(theta)
        if not (np.isfinite(parameters).all() and np.isfinite(covariance).all()):
            return False
        self.theta, self.covariance, self.parameters = theta, covariance, parameters
        self.updates += 1
        return True

    @property
    def parameters(self) -> np.ndarray:
        """pi = (m, m c, I_o) of the estimate, in ``ee``."""
        return self._parameters

    @parameters.setter
    def parameters(self, values: np.ndarray) -> None:
        self._parameters = values
        self._inertia = pin.Inertia.FromDynamicParameters(values)
        self._inertia_matrix = self._inertia.matrix()

    @property
    def inertia_matrix(self) -> np.ndarray:
        """(6, 6) spatial inertia of the estimate (ee axes, about the ee origin)."""
        return self._inertia_matrix

    @property
    def mass(self) -> float:
        return float(self.parameters[0])

    @property
    def physical(self) -> bool:
        """Positive mass and a pseudo-inertia that is positive definite (Wensing et al.)."""
        J = self._inertia.toPseudoInertia().toMatrix()
        return bool(self.parameters[0] > 0 and np.all(np.linalg.eigvalsh(J) > 0))
