"""The frame boundary: conventions, and the only place where 6-vectors change axes.

Conventions of the whole API (docs/design.md, "Conventions"):

* twists are ``(linear, angular)``; the linear part is the velocity of the frame's *origin*;
* wrenches are ``(force, torque)``, the torque taken about the origin of the frame they act on;
* quaternions are ``(x, y, z, w)``;
* a rotation matrix is named ``R_<to>_<from>``: ``v_to = R_to_from @ v_from``.

Pinocchio's free-flyer velocity is expressed in the *local* frame of the root body; ours is
in ``world``. Every conversion between the two goes through :func:`rotate6` here.
"""

from __future__ import annotations

import numpy as np

from .kernels import kernel, matvec


@kernel
def rotate6(R_to_from: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """A twist or wrench (both 3-vector halves) re-expressed in other axes, same point.

    Parameters
    ----------
    R_to_from : ndarray, shape (3, 3)
        The rotation from the vector's axes to the new ones.
    vector : ndarray, shape (6,)
        (linear, angular) or (force, torque).

    Returns
    -------
    ndarray, shape (6,)
        ``(R v[:3], R v[3:])``.
    """
    out = np.empty(6)
    out[:3] = matvec(R_to_from, vector[:3])
    out[3:] = matvec(R_to_from, vector[3:])
    return out


@kernel
def rotation_matrix(quaternion: np.ndarray) -> np.ndarray:
    """R of a unit quaternion (x, y, z, w), with the operations of Eigen's
    ``toRotationMatrix`` (Pinocchio's), so that the two agree to the bit."""
    x, y, z, w = quaternion[0], quaternion[1], quaternion[2], quaternion[3]
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = 1.0 - (tyy + tzz), txy - twz, txz + twy
    R[1, 0], R[1, 1], R[1, 2] = txy + twz, 1.0 - (txx + tzz), tyz - twx
    R[2, 0], R[2, 1], R[2, 2] = txz - twy, tyz + twx, 1.0 - (txx + tyy)
    return R


@kernel
def block_rotation(R_to_from: np.ndarray) -> np.ndarray:
    """diag(R, R): the (6, 6) matrix of :func:`rotate6`."""
    R6 = np.zeros((6, 6))
    R6[:3, :3] = R_to_from
    R6[3:, 3:] = R_to_from
    return R6


@kernel
def twist_to_child(quaternion: np.ndarray, twist_world: np.ndarray) -> np.ndarray:
    """A body's twist in ``world`` axes re-expressed in its own (the child frame of an
    odometry, REP 105), at its orientation ``quaternion`` (x, y, z, w), normalized."""
    q = quaternion / np.sqrt(np.sum(quaternion * quaternion))
    return rotate6(rotation_matrix(q).T, twist_world)


@kernel
def twist_from_child(quaternion: np.ndarray, twist_child: np.ndarray) -> np.ndarray:
    """The inverse of :func:`twist_to_child`: what a reader of an odometry computes, and
    the in-process loop from the navigation's solution, so that both get the same bits."""
    q = quaternion / np.sqrt(np.sum(quaternion * quaternion))
    return rotate6(rotation_matrix(q), twist_child)


def root_velocity_to_pinocchio(
    R_world_root: np.ndarray, twist_world: np.ndarray, joint_velocities: np.ndarray
) -> np.ndarray:
    """Pinocchio's velocity vector (local free-flyer twist, joint rates)."""
    return np.concatenate([rotate6(R_world_root.T, twist_world), joint_velocities])


def root_velocity_from_pinocchio(
    R_world_root: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(root twist in world, joint rates) from a Pinocchio velocity vector."""
    return rotate6(R_world_root, v[:6]), np.array(v[6:])


@kernel
def root_acceleration_from_pinocchio(
    R_world_root: np.ndarray, v: np.ndarray, a: np.ndarray
) -> np.ndarray:
    """World-frame time derivative of the root twist from Pinocchio's (v, a).

    Pinocchio's free-flyer acceleration is the derivative of the *local* velocity; the
    origin's classical acceleration adds ``omega x v`` in the local frame. (Compiled:
    numpy's ``cross`` costs ~20 µs on 3-vectors.)
    """
    local = np.empty(6)
    local[:3] = a[:3] + np.cross(v[3:6], v[:3])
    local[3:] = a[3:6]
    return rotate6(R_world_root, local)


@kernel
def momentum_about_origin(com: np.ndarray, linear: np.ndarray, angular: np.ndarray) -> np.ndarray:
    """(linear momentum, angular momentum about the origin) from the angular momentum
    about the centre of mass ``com``: L_O = L_c + c x P."""
    out = np.empty(6)
    out[:3] = linear
    out[3:] = angular + np.cross(com, linear)
    return out


@kernel
def root_bias_acceleration(v: np.ndarray) -> np.ndarray:
    """Pinocchio acceleration that corresponds to a zero world-frame twist rate.

    With ``v_local = R^T v_world``, d/dt ``v_local = -omega_local x v_local`` when the
    world-frame twist is constant (the angular part and the joints stay 0).
    """
    a = np.zeros_like(v)
    a[0] = v[1] * v[5] - v[2] * v[4]  # v[:3] x v[3:6]
    a[1] = v[2] * v[3] - v[0] * v[5]
    a[2] = v[0] * v[4] - v[1] * v[3]
    return a


@kernel
def twist_transform(r_from_to: np.ndarray) -> np.ndarray:
    """J with ``twist_to = J twist_from`` for two frames of one rigid body.

    ``[[E, -r x], [0, E]]`` with ``r`` from the 'from' origin to the 'to' origin (world);
    this is the paper's J_b of eq (8) for r = r_be.
    """
    x, y, z = r_from_to[0], r_from_to[1], r_from_to[2]
    J = np.eye(6)
    J[0, 4], J[0, 5] = z, -y  # -[r]x
    J[1, 3], J[1, 5] = -z, x
    J[2, 3], J[2, 4] = y, -x
    return J
