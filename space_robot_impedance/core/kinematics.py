"""Task-space kinematics of the end-effector, in the two task frames
(docs/design.md, "Task frames")."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from .model import FreeFloatingRobot


@dataclass
class RelativeKinematics:
    """The end-effector relative to the base, in base axes (the ``base`` task frame).

    This is the arm's fixed-base kinematics: ``twist = J phi_dot`` and
    ``twist_rate = J phi_ddot + drift``, whatever the base does.

    Attributes:
        placement: (4, 4) homogeneous pose of ``ee`` in ``base_link``; ``pose`` as an SE3.
        twist: (6,) velocity of the ee origin relative to the base and relative angular
            velocity, both in base axes.
        J: (6, n) arm Jacobian in base axes.
        drift: (6,) J_dot phi_dot.
    """

    placement: np.ndarray
    twist: np.ndarray
    J: np.ndarray
    drift: np.ndarray

    @cached_property
    def pose(self) -> pin.SE3:
        return pin.SE3(self.placement)


def relative_kinematics(
    robot: FreeFloatingRobot, phi: np.ndarray, phi_dot: np.ndarray
) -> RelativeKinematics:
    """One forward-kinematics pass of the arm with the base frame as the world.

    Parameters
    ----------
    robot : FreeFloatingRobot
        The chaser.
    phi : ndarray, shape (n,)
        Joint angles [rad].
    phi_dot : ndarray, shape (n,)
        Joint rates [rad/s].

    Returns
    -------
    RelativeKinematics
        The end-effector pose in the base frame, its Jacobian J (6, n) and the drift
        ``J_dot phi_dot``, base axes.
    """
    model, data = robot.model, robot.data
    q, v, a = robot.relative_coordinates
    q[7:], v[6:] = phi, phi_dot
    pin.forwardKinematics(model, data, q, v, a)
    pin.computeJointJacobians(model, data)  # from the placements of that pass
    placement = pin.updateFramePlacement(model, data, robot.ee_frame_id).homogeneous
    J = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:, 6:]
    drift = pin.getFrameClassicalAcceleration(
        model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
    ).vector
    return RelativeKinematics(placement, J @ phi_dot, J, drift.copy())
