"""Compiled small-matrix algebra for the hot paths (numba).

At the sizes of one robot (6x6, 7x7, 6x7) numpy spends about a microsecond of call overhead
per operation, and LAPACK's wrappers (numpy's or numba's) several, which is ten times the
arithmetic. The algebra that follows the Pinocchio calls in each equation group is therefore
one compiled kernel, written next to its equations (:mod:`.dynamics`, :mod:`.control`) with
the helpers below: products, a Cholesky inverse for the symmetric positive-definite inertias
and an LU solve with partial pivoting for the general systems. ``test/test_kernels.py``
checks each helper against ``numpy.linalg`` to round-off.

Compiled code keeps IEEE arithmetic (no fastmath) and numpy's error model: a singular or
indefinite matrix gives inf/NaN, never an exception, and the callers' finiteness checks see
it as before.

Compilation happens on first use and is cached on disk next to these sources (numba's
``cache=True``; ``NUMBA_CACHE_DIR`` moves it): the first process compiles, the others load.
numba keys a kernel's cache by its own source file only: after editing a helper here, delete
the caches (``*.nbi``, ``*.nbc``) so the kernels that call it compile again.
The ``compile_kernels`` executable compiles them all ahead (``make setup`` does, so that no
node pays it at start-up) and prints the time.
"""

from __future__ import annotations

import functools

import numba
import numpy as np

#: the decorator of every kernel: compiled once, cached on disk, IEEE results
kernel = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")


@kernel
def all_finite(x: np.ndarray) -> bool:
    """np.isfinite(x).all(), in one call."""
    for value in x.flat:
        if not np.isfinite(value):
            return False
    return True


@kernel
def offsets(sizes: np.ndarray) -> np.ndarray:
    """Where each of consecutive blocks of these sizes starts, and the total at the end."""
    starts = np.zeros(len(sizes) + 1, dtype=np.int64)
    starts[1:] = np.cumsum(sizes)
    return starts


@kernel
def block(buffer: np.ndarray, starts: np.ndarray, k: int, rows: int, cols: int) -> np.ndarray:
    """Block k of a packed buffer (``starts`` from :func:`offsets`) as a (rows, cols) view."""
    return buffer[starts[k] : starts[k + 1]].reshape((rows, cols))


@kernel
def matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A @ B."""
    n, k = A.shape
    m = B.shape[1]
    C = np.zeros((n, m))
    for i in range(n):
        for p in range(k):
            a = A[i, p]
            for j in range(m):
                C[i, j] += a * B[p, j]
    return C


@kernel
def matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A @ x."""
    n, k = A.shape
    y = np.zeros(n)
    for i in range(n):
        s = 0.0
        for p in range(k):
            s += A[i, p] * x[p]
        y[i] = s
    return y


@kernel
def spd_inverse(A: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric positive-definite matrix, L^-T L^-1 from its Cholesky factor
    A = L L^T (NaN where A is not positive definite)."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    L_inv = np.zeros((n, n))
    for j in range(n):
        L_inv[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * L_inv[k, j]
            L_inv[i, j] = s / L[i, i]
    return matmul(L_inv.T, L_inv)


@kernel
def solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with A X = B for a square A and a matrix B, by LU with partial pivoting (what
    LAPACK's gesv does)."""
    n = A.shape[0]
    LU = A.copy()
    X = B.copy()
    m = X.shape[1]
    for j in range(n):
        pivot = j
        for i in range(j + 1, n):
            if abs(LU[i, j]) > abs(LU[pivot, j]):
                pivot = i
        if pivot != j:
            for k in range(n):
                LU[j, k], LU[pivot, k] = LU[pivot, k], LU[j, k]
            for k in range(m):
                X[j, k], X[pivot, k] = X[pivot, k], X[j, k]
        for i in range(j + 1, n):
            f = LU[i, j] / LU[j, j]
            for k in range(j + 1, n):
                LU[i, k] -= f * LU[j, k]
            for k in range(m):
                X[i, k] -= f * X[j, k]
    for j in range(n - 1, -1, -1):
        for k in range(m):
            s = X[j, k]
            for i in range(j + 1, n):
                s -= LU[j, i] * X[i, k]
            X[j, k] = s / LU[j, j]
    return X


@kernel
def solve_vector(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with A x = b (:func:`solve` of one right-hand side)."""
    B = np.empty((len(b), 1))
    B[:, 0] = b
    return solve(A, B)[:, 0].copy()


@kernel
def symmetric_eigen(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(eigenvalues ascending, eigenvectors as columns) of a symmetric matrix, by cyclic
    Jacobi rotations: each zeroes one off-diagonal entry exactly, and the sweeps stop when
    the off-diagonal mass is round-off of the diagonal's (at most 50 sweeps; a non-finite
    input comes out non-finite). At 6x6 this is a few sweeps; LAPACK's wrappers cost
    more than the arithmetic, and Jacobi's small eigenvalues are relatively accurate."""
    n = S.shape[0]
    A = S.copy()
    V = np.eye(n)
    for _ in range(50):
        off = 0.0
        scale = 0.0
        for i in range(n):
            scale += A[i, i] * A[i, i]
            for j in range(i + 1, n):
                off += A[i, j] * A[i, j]
        if not off > 1e-36 * scale:  # also stops on NaN
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                if A[p, q] == 0.0:
                    continue
                # the rotation that zeroes A[p, q] (Golub & Van Loan, Alg. 8.5.1)
                tau = (A[q, q] - A[p, p]) / (2.0 * A[p, q])
                t = (1.0 if tau >= 0 else -1.0) / (abs(tau) + np.sqrt(1.0 + tau * tau))
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = t * c
                for k in range(n):
                    akp, akq = A[k, p], A[k, q]
                    A[k, p], A[k, q] = c * akp - s * akq, s * akp + c * akq
                for k in range(n):
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k], A[q, k] = c * apk - s * aqk, s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p], V[k, q] = c * vkp - s * vkq, s * vkp + c * vkq
    values = np.empty(n)
    for i in range(n):
        values[i] = A[i, i]
    order = np.argsort(values)
    return values[order], V[:, order].copy()
