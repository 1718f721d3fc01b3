"""Task-space kinematics of the end-effector, in the two task frames
(docs/design.md, "Task frames")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .model import FreeFloatingRobot


@dataclass(frozen=True)
class RelativeKinematics:
    """The end-effector relative to the base, in base axes (the ``base`` task frame).

    This is the arm's fixed-base kinematics: ``twist = J phi_dot`` and
    ``twist_rate = J phi_ddot + drift``, whatever the base does.

    Attributes:
        pose: pose of ``ee`` in ``base_link``.
        twist: (6,) velocity of the ee origin relative to the base and relative angular
            velocity, both in base axes.
        J: (6, n) arm Jacobian in base axes.
        drift: (6,) J_dot phi_dot.
    """

    pose: pin.SE3
    twist: np.ndarray
    J: np.ndarray
    drift: np.ndarray


def relative_kinematics(
    robot: FreeFloatingRobot, phi: np.ndarray, phi_dot: np.ndarray
) -> RelativeKinematics:
    model, data = robot.model, robot.data
    q = np.concatenate([np.zeros(3), [0.0, 0.0, 0.0, 1.0], phi])  # base frame as the world
    v = np.concatenate([np.zeros(6), phi_dot])
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:, 6:]
    drift = pin.getFrameClassicalAcceleration(
        model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
    ).vector
    return RelativeKinematics(
        pose=data.oMf[robot.ee_frame_id].copy(), twist=J @ phi_dot, J=J, drift=drift.copy()
    )
