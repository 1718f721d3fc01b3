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

**Errors in variables, by maximum likelihood.** Samples are averaged over windows of
``window`` seconds. The measured velocities u = (x_e_dot, phi_dot) carry the encoders' and
the navigation's noise into both sides of each relation, so least squares is biased towards
a lighter body, the more the heavier the body and the less it moves. The noise of one
period's u is white: its covariance Sigma_u is half the mean outer product of consecutive
differences (:meth:`GraspedInertiaEstimator.velocity_noise`; over 1 ms the motion itself
changes u by far less). A window's momentum residual ``r = z - C(p) h0 + X Y_h(v) pi`` then
has the covariance ``B Sigma_u B^T / N`` with ``B = [H_e + K(pi), H_em]`` (the compound's
momentum matrix, K the body's spatial inertia in world axes), an impulse residual ``K
(Sigma_x / N1 + Sigma_x / N2) K^T``, each plus an extra variance per kind of row and half
(linear, angular) that the residuals show beyond it (the wrist's noise, the navigation's
pose errors, model errors). Whitening each residual by its covariance at the current pi and
minimizing the sum of squares is the maximum-likelihood estimate of the errors-in-variables
model (the weights' dependence on pi is what removes the bias); the covariance is the
inverse of its Gauss-Newton information.

**Physically consistent.** The estimate is the maximum a posteriori body in Pinocchio's
log-Cholesky parameters theta (``pin.LogCholeskyParameters``: every theta is a body with
positive mass and a positive-definite inertia that satisfies the triangle inequalities),
from the prior (``estimated_target``, a Gaussian in theta of ``prior_std``) and every window
so far, by Levenberg-Marquardt in (h0, theta) from the last estimate. The prior is a
starting point, not a bound: where the data carry information they outweigh it as their
covariance says; where they carry none (an axis the tumble never turns about) the prior
holds.

Nothing here uses the true target.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .frames import block_rotation, rotate6
from .kernels import all_finite, kernel, matmul, matvec

ITERATIONS = 20  # Levenberg-Marquardt steps, at most, of the posterior per window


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
    momentum_matrix: np.ndarray,
    impulse: np.ndarray,
    transport: np.ndarray,
    R: np.ndarray,
    x_e_dot: np.ndarray,
    phi_dot: np.ndarray,
    H_e: np.ndarray,
    H_em: np.ndarray,
    p: np.ndarray,
    reading: np.ndarray,
    dt: float,
    s: float,
) -> None:
    """One period into a window's sums: ``regressor`` += X Y_h (the target's momentum
    regressor, world axes, about the ee origin); ``chaser`` += (z, p), z = H_e x_e_dot +
    H_em phi_dot (eq 7); ``momentum_matrix`` += [H_e, H_em] (z's map from the velocities,
    for their noise); ``impulse`` (2, 6) += the wrench on the target (minus the reading,
    world) times dt and s dt; ``transport`` (2, 6, 10) += the regressor of (0, p_dot x L)
    times dt and s dt (s: the window's elapsed fraction, for the triangular weights)."""
    A = matmul(block_rotation(R), momentum_regressor(rotate6(R.T, x_e_dot)))
    regressor += A
    chaser[:6] += matvec(H_e, x_e_dot) + matvec(H_em, phi_dot)
    chaser[6:] += p
    momentum_matrix[:, :6] += H_e
    momentum_matrix[:, 6:] += H_em
    u = -rotate6(R, reading) * dt
    impulse[0] += u
    impulse[1] += s * u
    for j in range(10):
        B = np.cross(x_e_dot[:3], A[:3, j]) * dt
        transport[0, 3:, j] += B
        transport[1, 3:, j] += s * B


@kernel
def _add_difference(noise: np.ndarray, previous: np.ndarray, velocities: np.ndarray) -> None:
    """``noise`` += d d^T with d the velocities minus the previous period's, which become
    ``previous``: over 1 ms the motion changes them by far less than white noise does."""
    n = len(velocities)
    for i in range(n):
        d_i = velocities[i] - previous[i]
        for j in range(n):
            noise[i, j] += d_i * (velocities[j] - previous[j])
    previous[:] = velocities


class _Window:
    """The sums of one window (:func:`_add_sample`)."""

    def __init__(self, n_velocities: int) -> None:
        self.regressor = np.zeros((6, 10))
        self.chaser = np.zeros(9)
        self.momentum_matrix = np.zeros((6, n_velocities))
        self.impulse = np.zeros((2, 6))
        self.transport = np.zeros((2, 6, 10))
        self.R = np.eye(3)
        self.count = 0


def _translation(p: np.ndarray) -> np.ndarray:
    """C(p) = [[I, 0], [-[p]x, I]]: a momentum about the world origin, taken about p."""
    C = np.eye(6)
    C[3:, :3] = -pin.skew(p)
    return C


VARIANCE_FLOOR = 1e-12  # of a block's starting variance
#: Pinocchio's spatial inertia (linear first) is linear in pi: I(pi)[:, c] = Y_h(e_c) pi
INERTIA_BASIS = np.stack([momentum_regressor(e) for e in np.eye(6)], axis=1).transpose(2, 0, 1)


@dataclass
class _Problem:
    """What one fit reads: the stacked rows, the velocities' noise, and where it starts."""

    data: dict[str, np.ndarray]
    Sigma: np.ndarray
    variance: np.ndarray  # the blocks' extra variances; the fit re-estimates them in place
    theta: np.ndarray
    h0: np.ndarray | None
    identified: bool


@dataclass
class _Posterior:
    theta: np.ndarray
    h0: np.ndarray
    theta_covariance: np.ndarray
    parameters: np.ndarray
    variance: np.ndarray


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
            momentum beyond what the velocities' noise explains (then the residuals show
            it).
        impulse_std: (linear [N s], angular [N m s]) the same for the wrist impulse rows.
        wrist_impulse: use the wrist impulse rows (False: momentum conservation only, no
            wrist sensor).
        min_windows: windows before the data enter the estimate.
        frozen: the estimate stays the prior (a control for studies).
        background: each window's posterior is solved in a worker thread: ``update`` never
            waits for a fit (a real-time loop, which a fit would hold for tens of
            milliseconds), and the new estimate is taken by the first ``update`` after the
            worker is done. False: solved at the window's close, inside that ``update``
            (lock-step: every run the same).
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
        background: bool = False,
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
        self._background = background
        self._worker: ThreadPoolExecutor | None = None  # made at the first background fit
        self._pending: Future | None = None
        self.reset()

    def reset(self) -> None:
        self._pending = None  # a fit of the data before the reset is dropped when it ends
        self.theta = self.theta_prior.copy()
        self.theta_covariance = self.prior_std**2 * np.eye(10)
        self.parameters = self._dynamic_parameters(self.theta)
        J = pin.LogCholeskyParameters(self.theta).calculateJacobian()
        self.covariance = J @ self.theta_covariance @ J.T
        self.h0: np.ndarray | None = None  # the compound's momentum, once fitted
        self._window: _Window | None = None
        self._previous: _Window | None = None
        self._momentum_rows: list[tuple[np.ndarray, ...]] = []
        self._impulse_rows: list[tuple[np.ndarray, ...]] = []
        self._difference_sum: np.ndarray | None = None  # sum of d d^T
        self._last_velocities: np.ndarray | None = None
        self._differences = 0
        #: extra variances of the momentum rows (linear, angular), the impulse rows (same)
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
        phi_dot: np.ndarray,
        H_e: np.ndarray,
        H_em: np.ndarray,
        ee_position: np.ndarray,
        reading: np.ndarray,
        period: float,
    ) -> bool:
        """Add one control period: the ee orientation and twist (world), the joint rates and
        the chaser's momentum matrices of eq (7) (``H_e``, ``H_em``: the inverted chain at
        the measured state), the ee position (world) and the tared wrist reading (sensor
        frame ``ee``). Returns whether the estimate was updated (at the end of a window).

        Raises ValueError, with the estimate and the window unchanged, for a non-finite
        sample: a bad sample never poisons the ones after it.
        """
        if self.frozen:
            return False
        if not all(
            all_finite(x) for x in (x_e_dot, phi_dot, H_e, H_em, ee_position, reading, R_world_ee)
        ):
            raise ValueError("inertia estimator: non-finite sample refused")
        taken = self._take_finished()
        velocities = np.concatenate((x_e_dot, phi_dot))
        if self._window is None:
            self._window = _Window(len(velocities))
        w = self._window
        _add_sample(
            w.regressor,
            w.chaser,
            w.momentum_matrix,
            w.impulse,
            w.transport,
            R_world_ee,
            x_e_dot,
            phi_dot,
            H_e,
            H_em,
            ee_position,
            reading,
            period,
            w.count * period / self.window,
        )
        if self._last_velocities is None:
            self._difference_sum = np.zeros((len(velocities), len(velocities)))
            self._last_velocities = velocities
        else:
            _add_difference(self._difference_sum, self._last_velocities, velocities)
            self._differences += 1
        w.R = R_world_ee
        w.count += 1
        self.samples += 1
        if w.count * period < self.window - 1e-12:
            return taken
        self._close_window()
        if not self._background:
            return self._apply(self._solve(self._problem()))
        if self._pending is None and self.windows >= self.min_windows:
            if self._worker is None:
                self._worker = ThreadPoolExecutor(1, "inertia_fit")
            self._pending = self._worker.submit(self._solve, self._problem())
        return taken

    def _close_window(self) -> None:
        """The window's momentum row and, with the one before, its impulse row."""
        w, self._window = self._window, None
        w.regressor /= w.count
        w.chaser /= w.count
        w.momentum_matrix /= w.count
        self.windows += 1
        C = _translation(w.chaser[6:])
        X = block_rotation(w.R)  # d K / d pi_j = X E_j X^T, K the body's inertia in world axes
        Kj = np.einsum("ab,jbc,dc->jad", X, INERTIA_BASIS, X)
        self._momentum_rows.append((w.chaser[:6], C, w.regressor, w.momentum_matrix, Kj, w.count))
        if self._previous is not None and self.wrist_impulse:
            M, y = self._impulse_row(self._previous, w)
            inverse_counts = 1.0 / self._previous.count + 1.0 / w.count
            self._impulse_rows.append((y, M, Kj, inverse_counts))
        self._previous = w

    @staticmethod
    def _impulse_row(first: _Window, second: _Window) -> tuple[np.ndarray, np.ndarray]:
        """(M, y), ``y = M pi``, of the wrist impulse between the centres of two consecutive
        windows: the difference of the momentum's window means is the rate integrated with
        weight s over the first window and 1 - s over the second."""
        M = second.regressor - first.regressor + first.transport[1]
        M += second.transport[0] - second.transport[1]
        y = first.impulse[1] + second.impulse[0] - second.impulse[1]
        return M, y

    def velocity_noise(self) -> np.ndarray:
        """(13, 13) covariance of one period's measured velocities (x_e_dot, phi_dot): half
        the mean outer product of consecutive differences (white noise; the motion's own
        change over a period is far smaller)."""
        Sigma = 0.5 * self._difference_sum / max(self._differences, 1)
        # exact data: the differences are the motion's, possibly rank-deficient
        return Sigma + np.eye(len(Sigma)) * (1e-12 * np.trace(Sigma) / len(Sigma) + 1e-30)

    def _stacked(self) -> dict[str, np.ndarray]:
        rows = {"momentum": self._momentum_rows, "impulse": self._impulse_rows}
        names = {"momentum": ("z", "C", "A", "G", "Kj", "count"), "impulse": ("y", "M", "Kj", "w")}
        return {
            f"{kind} {name}": np.array([row[i] for row in kept])
            for kind, kept in rows.items()
            for i, name in enumerate(names[kind])
        }

    def _noise(
        self, data: dict, Sigma: np.ndarray, kind: str, pi: np.ndarray, derivatives: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(S0, dS0/dpi): the covariance of each row that the velocities' noise explains,
        (n, 6, 6), and its derivatives (n, 10, 6, 6). The velocities' noise moves the body's
        momentum K(pi) x_e_dot (K: its spatial inertia in world axes) and, in a momentum row,
        the chaser's too: B = [H_e + K, H_em], the compound's momentum matrix."""
        Kj = data[f"{kind} Kj"]
        K = np.einsum("njab,j->nab", Kj, pi)
        if kind == "momentum":
            B = data["momentum G"].copy()
            B[:, :, :6] += K
            P = Sigma[:6, :] @ B.transpose(0, 2, 1)
            scale = 1.0 / data["momentum count"][:, None, None]
            S0 = B @ Sigma @ B.transpose(0, 2, 1) * scale
        else:
            P = Sigma[:6, :6] @ K.transpose(0, 2, 1)
            scale = data["impulse w"][:, None, None]
            S0 = K @ P * scale
        if not derivatives:
            return S0, None
        KP = Kj @ P[:, None]
        return S0, (KP + KP.transpose(0, 1, 3, 2)) * scale[:, None]

    def _evaluate(
        self,
        problem: _Problem,
        theta: np.ndarray,
        h0: np.ndarray,
        jacobian: bool,
    ) -> tuple[np.ndarray, np.ndarray | None, list[tuple[np.ndarray, np.ndarray]]]:
        """(e, de/d(h0, theta), [(residuals, explained covariance) of each kind]): every row's
        residual whitened by the Cholesky factor L of its noise covariance at this pi, and
        the prior's; e @ e is twice the negative log-posterior, up to a constant. With L
        depending on pi, de = L^-1 (dr - dL e) and dL = L Phi(L^-1 dS L^-T) (Phi: the lower
        triangle, half the diagonal)."""
        data, Sigma, variance = problem.data, problem.Sigma, problem.variance
        lc = pin.LogCholeskyParameters(theta)
        pi = np.asarray(lc.toDynamicParameters(), dtype=float)
        dpi_dtheta = lc.calculateJacobian() if jacobian else None
        parts, jacobians, blocks = [], [], []
        kinds = ["momentum"] + (["impulse"] if len(data["impulse y"]) else [])
        for kind, v in zip(kinds, (variance[:2], variance[2:]), strict=False):
            S0, dS = self._noise(data, Sigma, kind, pi, jacobian)
            L_inv = np.linalg.inv(np.linalg.cholesky(S0 + np.diag(np.repeat(v, 3))))
            if kind == "momentum":
                r = data["momentum z"] - data["momentum C"] @ h0 + data["momentum A"] @ pi
                dr_dpi, dr_dh0 = data["momentum A"], -data["momentum C"]
            else:
                r = data["impulse y"] - data["impulse M"] @ pi
                dr_dpi, dr_dh0 = -data["impulse M"], None
            e = np.einsum("nij,nj->ni", L_inv, r)
            parts.append(e.ravel())
            blocks.append((r, S0))
            if not jacobian:
                continue
            n = len(r)
            J = np.zeros((n, 6, 16))
            if dr_dh0 is not None:
                J[:, :, :6] = L_inv @ dr_dh0
            M = L_inv[:, None] @ dS @ L_inv.transpose(0, 2, 1)[:, None]
            phi = np.tril(M) - 0.5 * np.einsum("njii->nji", M)[..., None] * np.eye(6)
            de_dpi = L_inv @ dr_dpi - np.einsum("njab,nb->naj", phi, e)
            J[:, :, 6:] = de_dpi @ dpi_dtheta
            jacobians.append(J.reshape(6 * n, 16))
        parts.append((theta - self.theta_prior) / self.prior_std)
        if not jacobian:
            return np.concatenate(parts), None, blocks
        prior = np.zeros((10, 16))
        prior[:, 6:] = np.eye(10) / self.prior_std
        return np.concatenate(parts), np.vstack([*jacobians, prior]), blocks

    def _problem(self) -> _Problem:
        """A copy of what a fit needs (a worker reads it while the rows grow)."""
        return _Problem(
            self._stacked(),
            self.velocity_noise(),
            self.variance.copy(),
            self.theta.copy(),
            None if self.h0 is None else self.h0.copy(),
            self.identified,
        )

    def _fit(
        self, problem: _Problem
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        """(theta, h0, covariance of (h0, theta), the blocks of :meth:`_evaluate` there): the
        maximum a posteriori body, by Levenberg-Marquardt from the last estimate."""
        theta = problem.theta.copy()
        h0 = np.zeros(6) if problem.h0 is None else problem.h0.copy()
        e, J, blocks = self._evaluate(problem, theta, h0, True)
        if problem.h0 is None:  # linear in h0: one Gauss-Newton step in it alone is exact
            h0 = h0 - np.linalg.lstsq(J[:, :6], e, rcond=None)[0]
            e, J, blocks = self._evaluate(problem, theta, h0, True)
        damping = 1e-3
        for _ in range(ITERATIONS):
            H, g, cost = J.T @ J, J.T @ e, e @ e
            while damping < 1e12:
                step = np.linalg.solve(H + damping * np.diag(np.diag(H) + 1e-12), g)
                trial = self._trial(problem, theta - step[6:], h0 - step[:6])
                if trial @ trial <= cost:
                    break
                damping *= 10.0
            else:
                break
            theta, h0, damping = theta - step[6:], h0 - step[:6], max(damping / 10.0, 1e-9)
            e, J, blocks = self._evaluate(problem, theta, h0, True)
            if cost - e @ e <= 1e-9 * cost or np.abs(step[6:]).max() < 1e-7:
                break
        return theta, h0, np.linalg.inv(J.T @ J), blocks

    def _trial(self, problem: _Problem, theta: np.ndarray, h0: np.ndarray):
        """e at a trial step; infinite where the step leaves every body behind (a
        covariance that is no longer one, a non-finite body)."""
        try:
            e = self._evaluate(problem, theta, h0, False)[0]
        except np.linalg.LinAlgError:
            return np.full(1, np.inf)
        return e if np.isfinite(e).all() else np.full(1, np.inf)

    def _reweight(self, blocks: list[tuple[np.ndarray, np.ndarray]], variance: np.ndarray) -> None:
        """Each block's extra variance v (in ``variance``): what its residuals show beyond
        the velocities' noise (model errors, the wrist's noise and saturation, the
        navigation's pose errors). v is the one at which the residuals, whitened by their
        half's covariance S0 + v I, have unit variance (bisection in log v: the statistic
        falls as v grows); the diagonal of the residuals would miss an excess along a
        direction S0 calls quiet."""
        floor = VARIANCE_FLOOR * self.start_variance
        for b, (r, S0) in zip((0, 2), blocks, strict=False):
            for half in range(2):
                h = slice(3 * half, 3 * half + 3)
                S_h, r_h = S0[:, h, h], r[:, h]

                def excess(v: float, S_h=S_h, r_h=r_h) -> float:
                    whitened = np.linalg.solve(S_h + v * np.eye(3), r_h[..., None])[..., 0]
                    return float(np.mean(np.einsum("ni,ni->n", r_h, whitened))) - 3.0

                low, high = np.log(floor[b + half]), np.log(max(np.mean(r_h**2), floor[b + half]))
                if excess(np.exp(low)) <= 0.0:
                    variance[b + half] = floor[b + half]
                    continue
                for _ in range(40):
                    middle = 0.5 * (low + high)
                    low, high = (middle, high) if excess(np.exp(middle)) > 0.0 else (low, middle)
                variance[b + half] = np.exp(high)

    def _solve(self, problem: _Problem) -> _Posterior | None:
        """The posterior of the prior and every window of ``problem``, with the blocks'
        extra variances re-estimated from its residuals in turn (twice; three times at
        first); None while there are too few windows or they do not determine it yet. Reads
        nothing of this estimator's state but its settings: a worker may run it."""
        if len(problem.data["momentum z"]) < self.min_windows:
            return None
        try:
            for _ in range(2 if problem.identified else 3):
                self._reweight(self._fit(problem)[3], problem.variance)
            theta, h0, covariance, _ = self._fit(problem)
        except np.linalg.LinAlgError:  # the rows do not determine the unknowns yet
            return None
        theta_covariance = 0.5 * (covariance[6:, 6:] + covariance[6:, 6:].T)
        parameters = self._dynamic_parameters(theta)
        if not (np.isfinite(parameters).all() and np.isfinite(theta_covariance).all()):
            return None
        return _Posterior(theta, h0, theta_covariance, parameters, problem.variance)

    def _apply(self, posterior: _Posterior | None) -> bool:
        """Take a solved posterior as the estimate; whether there was one."""
        if posterior is None:
            return False
        self.theta, self.h0 = posterior.theta, posterior.h0
        self.theta_covariance, self.variance = posterior.theta_covariance, posterior.variance
        self.parameters = posterior.parameters
        J = pin.LogCholeskyParameters(posterior.theta).calculateJacobian()
        self.covariance = J @ posterior.theta_covariance @ J.T
        self.updates += 1
        self.identified = True
        return True

    def _take_finished(self) -> bool:
        """A background fit that has ended is taken (its error, if any, raised here)."""
        pending = self._pending
        if pending is None or not pending.done():
            return False
        self._pending = None
        return self._apply(pending.result())

    @property
    def background(self) -> bool:
        """Fits run in a worker thread (``background=True``)."""
        return self._background

    def __getstate__(self) -> dict:
        """A copy (``copy.deepcopy``, pickle) has no worker and no fit under way: it makes
        its own worker when it needs one."""
        return {**self.__dict__, "_worker": None, "_pending": None}

    def wait(self) -> bool:
        """Until a background fit under way has ended, then take it (lock-step tests and the
        end of a run); whether the estimate changed."""
        if self._pending is not None:
            self._pending.exception()  # waits
        return self._take_finished()

    def close(self) -> None:
        """Stop the worker (a fit under way is dropped); inline estimators have none."""
        self._pending = None
        if self._worker is not None:
            self._worker.shutdown(wait=False, cancel_futures=True)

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
