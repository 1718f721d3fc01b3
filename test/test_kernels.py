"""The compiled helpers give numpy.linalg's and Pinocchio's results to round-off, and keep
numpy's error model (NaN/inf, no exception) on singular or indefinite input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from space_robot_impedance.core import kernels
from space_robot_impedance.core.estimation import spatial_inertia_world, velocity_wrench_world
from space_robot_impedance.core.frames import (
    block_rotation,
    rotate6,
    rotation_matrix,
    twist_transform,
)

RNG = np.random.default_rng(7)


def _spd(n: int) -> np.ndarray:
    A = RNG.normal(size=(n, n))
    return A @ A.T + 0.1 * np.eye(n)


@pytest.mark.parametrize("shape", [(6, 6, 6), (6, 7, 8), (7, 6, 1), (13, 13, 13)])
def test_products_equal_numpy(shape):
    n, k, m = shape
    A, B, x = RNG.normal(size=(n, k)), RNG.normal(size=(k, m)), RNG.normal(size=k)
    np.testing.assert_allclose(kernels.matmul(A, B), A @ B, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(kernels.matvec(A, x), A @ x, rtol=1e-13, atol=1e-13)
    # transposed and reversed views are read as numpy reads them
    np.testing.assert_allclose(kernels.matmul(B.T, A.T), (A @ B).T, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(
        kernels.matvec(A[::-1, ::-1], x[::-1]), (A @ x)[::-1], rtol=1e-13, atol=1e-13
    )


@pytest.mark.parametrize("n", [1, 6, 7, 13])
def test_spd_inverse_and_solve_equal_numpy(n):
    A = _spd(n)
    np.testing.assert_allclose(kernels.spd_inverse(A), np.linalg.inv(A), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(kernels.spd_inverse(A) @ A, np.eye(n), atol=1e-10)
    general, B = RNG.normal(size=(n, n)) + 3 * np.eye(n), RNG.normal(size=(n, 8))
    np.testing.assert_allclose(
        kernels.solve(general, B), np.linalg.solve(general, B), rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(general @ kernels.solve(general, B), B, atol=1e-10)


def test_solve_pivots():
    """A zero leading entry needs the row swap (no pivoting would divide by zero)."""
    A = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 3.0], [4.0, -3.0, 8.0]])
    B = np.array([[1.0], [2.0], [3.0]])
    np.testing.assert_allclose(kernels.solve(A, B), np.linalg.solve(A, B), rtol=1e-12)


def test_singular_and_indefinite_give_non_finite_values_not_exceptions():
    assert not np.isfinite(kernels.solve(np.zeros((3, 3)), np.ones((3, 1)))).all()
    assert not np.isfinite(kernels.spd_inverse(-np.eye(4))).all()


@pytest.mark.parametrize("n", [1, 2, 6, 7, 13])
@pytest.mark.parametrize("spread", [0.0, 5.0])
def test_symmetric_eigen_equals_numpy(n, spread):
    """Eigenvalues ascending as eigh's (also over five decades, a near-singular Jacobian's
    A A^T), orthonormal eigenvectors that rebuild the matrix."""
    A = RNG.normal(size=(n, n + 1)) * np.logspace(0, -spread, n)[:, None]
    S = A @ A.T
    values, V = kernels.symmetric_eigen(S)
    scale = np.abs(S).max()
    np.testing.assert_allclose(values, np.linalg.eigvalsh(S), rtol=0, atol=1e-14 * scale)
    np.testing.assert_allclose(V.T @ V, np.eye(n), atol=1e-13)
    np.testing.assert_allclose(V @ np.diag(values) @ V.T, S, rtol=0, atol=1e-14 * scale)
    # repeated eigenvalues and an already diagonal matrix
    np.testing.assert_array_equal(kernels.symmetric_eigen(np.diag([3.0, 1.0, 2.0]))[0], [1, 2, 3])
    assert not np.isfinite(kernels.symmetric_eigen(np.full((3, 3), np.nan))[0]).any()


def test_frame_helpers_equal_their_definitions():
    R = pin.exp3(RNG.normal(size=3))
    r, v = RNG.normal(size=3), RNG.normal(size=6)
    np.testing.assert_allclose(block_rotation(R) @ v, rotate6(R, v), rtol=1e-14, atol=1e-15)
    expected = np.eye(6)
    expected[:3, 3:] = -pin.skew(r)
    np.testing.assert_array_equal(twist_transform(r), expected)
    for _ in range(1000):  # Eigen's operations: the same bits as Pinocchio's
        quaternion = RNG.normal(size=4)
        quaternion /= np.linalg.norm(quaternion)
        np.testing.assert_array_equal(
            rotation_matrix(quaternion), pin.Quaternion(quaternion).toRotationMatrix()
        )


def test_estimated_body_terms_equal_pinocchio():
    """M and b of the grasped body (world axes, about the ee origin) from Pinocchio's spatial
    algebra: the Newton-Euler wrench at a zero world-frame twist rate."""
    inertia = pin.Inertia(3.0, RNG.normal(size=3), np.diag([1.0, 2.0, 2.5]))
    R = pin.exp3(RNG.normal(size=3))
    twist = RNG.normal(size=6)
    X = block_rotation(R)
    np.testing.assert_allclose(
        spatial_inertia_world(inertia.matrix(), R), X @ inertia.matrix() @ X.T, atol=1e-13
    )
    twist_ee = rotate6(R.T, twist)
    v = pin.Motion(twist_ee)
    a = pin.Motion(np.cross(twist_ee[:3], twist_ee[3:]), np.zeros(3))
    expected = rotate6(R, (inertia * a).vector + inertia.vxiv(v).vector)
    np.testing.assert_allclose(
        velocity_wrench_world(inertia.matrix(), R, twist), expected, rtol=1e-12, atol=1e-13
    )
