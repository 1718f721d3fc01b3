"""Helpers shared by the tests: the chaser URDF, seeded random states, a relative-error check."""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

from space_robot_impedance.core.model import RobotState

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHASER_URDF = os.path.join(REPO, "config", "chaser.urdf")


def random_state(rng: np.random.Generator, n: int = 7, speed: float = 0.5) -> RobotState:
    """A random state with non-zero base twist and joint rates (so non-zero momentum)."""
    quat = pin.Quaternion(rng.normal(size=4))
    quat.normalize()
    return RobotState(
        base_position=rng.normal(size=3),
        base_orientation=quat.coeffs(),
        base_twist=speed * rng.normal(size=6),
        joint_positions=rng.uniform(-2.0, 2.0, n),
        joint_velocities=speed * rng.normal(size=n),
    )


def assert_rel_close(actual, expected, rtol: float, what: str = "") -> None:
    """Relative error in the Frobenius norm, with both arrays in the failure message."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = max(np.linalg.norm(expected), np.finfo(float).tiny)
    error = np.linalg.norm(actual - expected) / scale
    assert error <= rtol, (
        f"{what}: relative error {error:.3e} > {rtol:.1e}\n"
        f"actual=\n{actual}\nexpected=\n{expected}"
    )
