"""Online identification of the grasped body's inertia (docs/design.md, "Identification").

The target is rigid on the end-effector, so in ``ee`` axes its ten inertial parameters
pi = (m, m c, I_o) (Pinocchio's dynamic parameters, about the ee origin) are constant, and
its spatial momentum about the ee origin is linear in them: ``h_target = Y_h(v) pi``, v the
ee twist in ee axes (:func:`momentum_regressor`). Two relations follow, both in velocities
(no acceleration is differentiated from noisy encoders):

* **Momentum conservation** (Murotsu et al.; Rackl, Lampariello & Albu-Schaeffer 2013). The
  free-floating compound's total momentum h0 (world: linear, angular about the world origin)
  is constant after the grasp. Taken about the ee origin and split into the chaser's part
  (eq 7, from the measured state and the chaser's own model) and the target's:
  ``z = C(p) h0 - X Y_h(v) pi``, z the chaser's momentum about the ee origin, X = diag(R, R)
  and ``C(p) = [[I, 0], [-[p]x, I]]``. It needs the encoders and the base's navigation, not
  the wrist sensor; h0 is six more unknowns.
* **The wrist impulse.** The wrench on the target (minus the tared reading, world axes,
  about the ee origin) changes its momentum: ``d/dt (X Y_h pi) = w - (0, p_dot x L)``, L
  the target's linear momentum (the reference point moves). Between the centres of two
  consecutive windows (a triangular weight over both) it needs the reading's integral, not
  a derivative of anything.

Samples are averaged over windows of ``window`` seconds. A window's momentum rows are
instrumented by the previous window's regressor, its impulse rows by the impulse regressor
two windows back (instrumental variables): encoder noise is on both sides of each relation,
so least squares would be biased towards a lighter target (errors-in-variables, about 9 %
for Table I's target), whereas a window's noise is independent of an earlier one's. Each
kind of row and half (linear, angular) is weighted by its own residuals' variance; the
covariance of the fit is the instrumental-variable sandwich.

**Physically consistent.** The estimate is the maximum a posteriori body in Pinocchio's
log-Cholesky parameters theta (``pin.LogCholeskyParameters``: every theta is a body with
positive mass and a positive-definite inertia that satisfies the triangle inequalities),
from the prior (``estimated_target``, a Gaussian in theta of ``prior_std``) and the fit
with its covariance. The prior is a starting point, not a bound: where the data carry
information they outweigh it as their covariance says; where they carry none (an axis the
tumble never turns about) the prior holds.

Nothing here uses the true target.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .frames import block_rotation, rotate6
from .kernels import all_finite, kernel, matmul, matvec

ITERATIONS = 20  # Gauss-Newton steps, at most, of the posterior per window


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


@kernel
def momentum_regressor(twist: np.ndarray) -> np.ndarray:
    """(6, 10) Y_h with ``h = Y_h(v) pi``: a rigid body's spatial momentum (linear, angular
    about its frame's origin) in the frame's axes at the frame's twist v = (linear, angular),
    for Pinocchio's dynamic parameters pi = (m, m c, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) about that
    origin. It is ``pin.bodyRegressor(0, v)`` (the momentum is the wrench of acceleration v
    at rest), compiled for the per-period sums."""
    vx, vy, vz, wx, wy, wz = twist[0], twist[1], twist[2], twist[3], twist[4], twist[5]
    Y = np.zeros((6, 10))
    Y[0, 0], Y[1, 0], Y[2, 0] = vx, vy, vz
    # omega x (m c) in the linear rows, (m c) x v in the angular rows
    Y[0, 2], Y[0, 3], Y[1, 1], Y[1, 3], Y[2, 1], Y[2, 2] = -wz, wy, wz, -wx, -wy, wx
    Y[3, 2], Y[3, 3], Y[4, 1], Y[4, 3], Y[5, 1], Y[5, 2] = vz, -vy, -vz, vx, vy, -vx
    Y[3, 4], Y[3, 5], Y[3, 7] = wx, wy, wz
    Y[4, 5], Y[4, 6], Y[4, 8] = wx, wy, wz
    Y[5, 7], Y[5, 8], Y[5, 9] = wx, wy, wz
    return Y


@kernel
def _add_sample(
    regressor: np.ndarray,
    chaser: np.ndarray,
    impulse: np.ndarray,
    transport: np.ndarray,
    R: np.ndarray,
    x_e_dot: np.ndarray,
    momentum: np.ndarray,
    p: np.ndarray,
    reading: np.ndarray,
    dt: float,
    s: float,
) -> None:
    """One period into a window's sums: ``regressor`` += X Y_h (the target's momentum
    regressor, world axes, about the ee origin); ``chaser`` += (z, p); ``impulse`` (2, 6)
    += the wrench on the target (minus the reading, world) times dt and s dt; ``transport``
    (2, 6, 10) += the regressor of (0, p_dot x L) times dt and s dt (s: the window's elapsed
    fraction, for the triangular weights)."""
    A = matmul(block_rotation(R), momentum_regressor(rotate6(R.T, x_e_dot)))
    regressor += A
    chaser[:6] += momentum
    chaser[6:] += p
    u = -rotate6(R, reading) * dt
    impulse[0] += u
    impulse[1] += s * u
    for j in range(10):
        B = np.cross(x_e_dot[:3], A[:3, j]) * dt
        transport[0, 3:, j] += B
        transport[1, 3:, j] += s * B


class _Window:
    """The sums of one window (:func:`_add_sample`)."""

    def __init__(self) -> None:
        self.regressor = np.zeros((6, 10))
        self.chaser = np.zeros(9)
        self.impulse = np.zeros((2, 6))
        self.transport = np.zeros((2, 6, 10))
        self.count = 0


def _translation(p: np.ndarray) -> np.ndarray:
    """C(p) = [[I, 0], [-[p]x, I]]: a momentum about the world origin, taken about p."""
    C = np.eye(6)
    C[3:, :3] = -pin.skew(p)
    return C


#: the kinds of rows and their halves, in the order of the weights
BLOCKS = ("momentum linear", "momentum angular", "impulse linear", "impulse angular")
UNKNOWNS = 16  # h0 (6) and pi (10)
VARIANCE_FLOOR = 1e-12  # of a block's starting variance


class GraspedInertiaEstimator:
    """Identification of the grasped body from momentum conservation and the wrist impulse.

    Args:
        prior: spatial inertia of the prior guess in the ``ee`` frame (Table II): where the
            estimate starts, and what holds where the data carry no information.
        prior_std: standard deviation of the prior in log-Cholesky parameters theta (alpha,
            d: logs, so 1 is a factor e^2 of mass at 1 sigma; t: the centre of mass [m]; s:
            ratios).
        window: [s] of the windows over which samples are averaged; an update per window.
        momentum_std: (linear [N s], angular [N m s]) starting noise of a window's mean
            momentum (the weights are then the residuals' own).
        impulse_std: (linear [N s], angular [N m s]) the same for the wrist impulse rows.
        wrist_impulse: use the wrist impulse rows (False: momentum conservation only, no
            wrist sensor).
        min_windows: windows before the data enter the estimate.
        frozen: the estimate stays the prior (a control for studies).
    """

    def __init__(
        self,
        prior: pin.Inertia,
        prior_std: float = 1.0,
        window: float = 0.5,
        momentum_std: tuple[float, float] = (0.01, 0.01),
        impulse_std: tuple[float, float] = (0.01, 0.01),
        wrist_impulse: bool = True,
        min_windows: int = 6,
        frozen: bool = False,
    ) -> None:
        checks = {
            "prior_std": prior_std,
            "window": window,
            "momentum_std[0]": momentum_std[0],
            "momentum_std[1]": momentum_std[1],
            "impulse_std[0]": impulse_std[0],
            "impulse_std[1]": impulse_std[1],
        }
        for name, value in checks.items():
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"estimator.{name} = {value!r}: must be finite and > 0")
        if min_windows < 4:
            raise ValueError(f"estimator.min_windows = {min_windows!r}: must be >= 4")
        self.theta_prior = log_cholesky(prior)
        self.prior_std, self.window = float(prior_std), float(window)
        self.start_variance = np.array([*momentum_std, *impulse_std], dtype=float) ** 2
        self.wrist_impulse, self.min_windows, self.frozen = wrist_impulse, min_windows, frozen
        self.reset()

    def reset(self) -> None:
        self.theta = self.theta_prior.copy()
        self.theta_covariance = self.prior_std**2 * np.eye(10)
        self.parameters = self._dynamic_parameters(self.theta)
        J = pin.LogCholeskyParameters(self.theta).calculateJacobian()
        self.covariance = J @ self.theta_covariance @ J.T
        self._window, self._previous = _Window(), None
        self._rows: list[dict[str, tuple[np.ndarray, np.ndarray]]] = []  # the last two windows'
        n = UNKNOWNS
        self._sums = {
            "ZM": np.zeros((4, n, n)),
            "Zy": np.zeros((4, n)),
            "ZZ": np.zeros((4, n, n)),
            "MM": np.zeros((4, n, n)),
            "My": np.zeros((4, n)),
            "yy": np.zeros(4),
            "rows": np.zeros(4),
        }
        self.variance = self.start_variance.copy()
        self.samples = self.windows = self.updates = 0
        self.identified = False

    @staticmethod
    def _dynamic_parameters(theta: np.ndarray) -> np.ndarray:
        return np.asarray(pin.LogCholeskyParameters(theta).toDynamicParameters(), dtype=float)

    def update(
        self,
        R_world_ee: np.ndarray,
        x_e_dot: np.ndarray,
        momentum: np.ndarray,
        ee_position: np.ndarray,
        reading: np.ndarray,
        period: float,
    ) -> bool:
        """Add one control period: the ee orientation and twist (world) and the chaser's
        momentum about the ee origin (eq 7), all from the measured state, the ee position
        (world) and the tared wrist reading (sensor frame ``ee``). Returns whether the
        estimate was updated (at the end of a window).

        Raises ValueError, with the estimate and the window unchanged, for a non-finite
        sample: a bad sample never poisons the ones after it.
        """
        if self.frozen:
            return False
        if not (
            all_finite(x_e_dot)
            and all_finite(momentum)
            and all_finite(ee_position)
            and all_finite(reading)
            and all_finite(R_world_ee)
        ):
            raise ValueError("inertia estimator: non-finite sample refused")
        w = self._window
        _add_sample(
            w.regressor,
            w.chaser,
            w.impulse,
            w.transport,
            R_world_ee,
            x_e_dot,
            momentum,
            ee_position,
            reading,
            period,
            w.count * period / self.window,
        )
        w.count += 1
        self.samples += 1
        if w.count * period < self.window - 1e-12:
            return False
        self._close_window()
        return self._solve()

    def _close_window(self) -> None:
        """The window's rows, instrumented by earlier windows' rows, into the sums."""
        w, self._window = self._window, _Window()
        w.regressor /= w.count
        w.chaser /= w.count
        self.windows += 1
        rows = {"momentum": (np.hstack([_translation(w.chaser[6:]), -w.regressor]), w.chaser[:6])}
        if self._previous is not None and self.wrist_impulse:
            rows["impulse"] = self._impulse_row(self._previous, w)
        self._previous = w
        # momentum: the previous window's regressor; impulse (two windows): two rows back
        history = self._rows
        instruments = {
            "momentum": history[-1].get("momentum") if history else None,
            "impulse": history[-2].get("impulse") if len(history) >= 2 else None,
        }
        self._rows = [*history[-1:], rows]
        sums = self._sums
        for kind, (M, y) in rows.items():
            if instruments[kind] is None:
                continue
            Z = instruments[kind][0]
            for half, name in enumerate(("linear", "angular")):
                b, h = BLOCKS.index(f"{kind} {name}"), slice(3 * half, 3 * half + 3)
                sums["ZM"][b] += Z[h].T @ M[h]
                sums["Zy"][b] += Z[h].T @ y[h]
                sums["ZZ"][b] += Z[h].T @ Z[h]
                sums["MM"][b] += M[h].T @ M[h]
                sums["My"][b] += M[h].T @ y[h]
                sums["yy"][b] += y[h] @ y[h]
                sums["rows"][b] += 3

    @staticmethod
    def _impulse_row(first: _Window, second: _Window) -> tuple[np.ndarray, np.ndarray]:
        """(M, y) of the wrist impulse between the centres of two consecutive windows:
        the difference of the momentum's window means is the rate integrated with weight s
        over the first window and 1 - s over the second."""
        transport = first.transport[1] + second.transport[0] - second.transport[1]
        M = np.zeros((6, UNKNOWNS))
        M[:, 6:] = second.regressor - first.regressor + transport
        y = first.impulse[1] + second.impulse[0] - second.impulse[1]
        return M, y

    def _identified(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(pi, covariance) of the instrumental-variable fit of the rows so far, each block
        weighted by its residuals' variance; None while they do not determine it."""
        if self.windows < self.min_windows:
            return None
        try:
            x, covariance, variance = self._fit(self.variance)
        except np.linalg.LinAlgError:  # the rows do not determine the unknowns yet
            return None
        if not (np.isfinite(x).all() and np.isfinite(covariance).all()):
            return None
        self.variance = variance
        P = 0.5 * (covariance[6:, 6:] + covariance[6:, 6:].T)
        return x[6:], P

    def _fit(self, variance: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, covariance, variance): the fit reweighted by its blocks' residuals."""
        sums, used = self._sums, self._sums["rows"] > 0
        # a block's variance stays above VARIANCE_FLOOR of its starting value: exact data
        # would otherwise weigh one block 1e30 times another and drown it in round-off
        floor = VARIANCE_FLOOR * self.start_variance
        for _ in range(3):
            weight = np.where(used, 1.0 / variance, 0.0)
            S = np.einsum("b,bij->ij", weight, sums["ZM"])
            x = np.linalg.solve(S, np.einsum("b,bi->i", weight, sums["Zy"]))
            residual = sums["yy"] - 2 * sums["My"] @ x + np.einsum("i,bij,j->b", x, sums["MM"], x)
            per_row = residual / np.maximum(sums["rows"], 1)
            variance = np.where(used, np.maximum(per_row, floor), variance)
        weight = np.where(used, 1.0 / variance, 0.0)
        S = np.einsum("b,bij->ij", weight, sums["ZM"])
        S_inv = np.linalg.inv(S)
        x = S_inv @ np.einsum("b,bi->i", weight, sums["Zy"])
        return x, S_inv @ np.einsum("b,bij->ij", weight, sums["ZZ"]) @ S_inv.T, variance

    def _solve(self) -> bool:
        """The posterior of the prior and the identified pi (Gauss-Newton in theta)."""
        identified = self._identified()
        if identified is None:
            return False
        pi_hat, P = identified
        eigenvalues, vectors = np.linalg.eigh(P)
        # the sandwich is positive semi-definite; a negative eigenvalue is round-off
        eigenvalues = np.maximum(eigenvalues, 1e-12 * eigenvalues[-1])
        information = (vectors / eigenvalues) @ vectors.T
        prior_information = 1.0 / self.prior_std**2

        def cost(theta: np.ndarray) -> float:
            r = self._dynamic_parameters(theta) - pi_hat
            d = theta - self.theta_prior
            return float(r @ information @ r + prior_information * d @ d)

        theta = self.theta.copy()
        current = cost(theta)
        for _ in range(ITERATIONS):
            lc = pin.LogCholeskyParameters(theta)
            J = lc.calculateJacobian()
            r = np.asarray(lc.toDynamicParameters()) - pi_hat
            H = J.T @ information @ J + prior_information * np.eye(10)
            g = J.T @ information @ r + prior_information * (theta - self.theta_prior)
            step = np.linalg.solve(H, g)
            t = 1.0
            while t > 1e-6 and not cost(theta - t * step) <= current:
                t *= 0.5
            if t <= 1e-6:
                break
            theta = theta - t * step
            current = cost(theta)
            if np.abs(t * step).max() < 1e-10:
                break
        J = pin.LogCholeskyParameters(theta).calculateJacobian()
        H = J.T @ information @ J + prior_information * np.eye(10)
        theta_covariance = np.linalg.inv(H)
        parameters = self._dynamic_parameters(theta)
        if not (np.isfinite(parameters).all() and np.isfinite(theta_covariance).all()):
            return False
        self.theta, self.theta_covariance, self.parameters = theta, theta_covariance, parameters
        self.covariance = J @ theta_covariance @ J.T
        self.updates += 1
        self.identified = True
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
    def inertia(self) -> pin.Inertia:
        """The estimate as a Pinocchio inertia (ee axes, about the ee origin)."""
        return self._inertia

    @property
    def inertia_matrix(self) -> np.ndarray:
        """(6, 6) spatial inertia of the estimate (ee axes, about the ee origin)."""
        return self._inertia_matrix

    @property
    def mass(self) -> float:
        return float(self.parameters[0])

    @property
    def standard_deviation(self) -> np.ndarray:
        """(10,) of pi, from ``covariance``."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def physical(self) -> bool:
        """Positive mass and a pseudo-inertia that is positive definite (Wensing et al.)."""
        J = self._inertia.toPseudoInertia().toMatrix()
        return bool(self.parameters[0] > 0 and np.all(np.linalg.eigvalsh(J) > 0))
