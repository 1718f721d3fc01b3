"""What a viewer draws of the capture (ROS-free): the robot description with the grasped
target in it, and the bodies as simple shapes at their poses.

The shapes are the bodies' *equivalent boxes*: the uniform box of the same mass and principal
moments of inertia, so what is drawn is what the dynamics see (a box of sides a, b, c has
I_1 = m (b^2 + c^2) / 12, and cyclically).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .model import Compound

TARGET_LINK = "target"


def equivalent_box(mass: float, principal_moments: np.ndarray) -> np.ndarray:
    """(a, b, c) of the uniform box with this mass and these principal moments (a along the
    first axis); a moment set that no box has (the triangle inequality at its limit) gives
    flat sides of 1 mm rather than an error: this is for drawing."""
    I1, I2, I3 = np.asarray(principal_moments, dtype=float)
    squares = 6.0 / mass * np.array([I2 + I3 - I1, I1 + I3 - I2, I1 + I2 - I3])
    return np.sqrt(np.maximum(squares, 1e-6))


def principal_frame(inertia: pin.Inertia) -> tuple[pin.SE3, np.ndarray]:
    """The body's principal frame (at its centre of mass, in the body's frame) and its
    principal moments, ascending."""
    moments, axes = np.linalg.eigh(inertia.inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    return pin.SE3(axes, inertia.lever), moments


def description_with_target(
    urdf: str, ee_link: str, grasp_offset, grasp_orientation, box: np.ndarray
) -> str:
    """The URDF text with the grasped target as a link of its own: a box ``box`` [m] fixed to
    ``ee_link`` at the target's principal frame (visual only: the robot's own inertials stay
    what the controller's model reads). Raises ValueError if the URDF has no such link."""
    root = ET.fromstring(urdf)
    if not any(link.get("name") == ee_link for link in root.iter("link")):
        raise ValueError(f"the URDF has no link {ee_link!r} to fix the target to")
    x, y, z, w = (float(v) for v in grasp_orientation)
    roll, pitch, yaw = pin.rpy.matrixToRpy(pin.Quaternion(w, x, y, z).toRotationMatrix())
    link = ET.SubElement(root, "link", name=TARGET_LINK)
    visual = ET.SubElement(link, "visual")
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, "box", size=" ".join(f"{side:.6g}" for side in box))
    material = ET.SubElement(visual, "material", name="target")
    ET.SubElement(material, "color", rgba="0.85 0.45 0.1 0.8")
    joint = ET.SubElement(root, "joint", name=f"{ee_link}_to_{TARGET_LINK}", type="fixed")
    ET.SubElement(joint, "parent", link=ee_link)
    ET.SubElement(joint, "child", link=TARGET_LINK)
    ET.SubElement(
        joint,
        "origin",
        xyz=" ".join(f"{float(v):.9g}" for v in grasp_offset),
        rpy=f"{roll:.9g} {pitch:.9g} {yaw:.9g}",
    )
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class BodyShape:
    """One body as drawn: ``kind`` 'box' (``size`` its sides) or 'line' (``points`` the
    polyline through the joints), at ``pose`` in ``world``."""

    name: str
    kind: str
    pose: pin.SE3
    size: np.ndarray | None = None
    points: np.ndarray | None = None


class CaptureShapes:
    """The base and the target as their equivalent boxes and the arm as the polyline through
    its joint origins to the end-effector, of ``compound`` at a configuration."""

    def __init__(self, compound: Compound) -> None:
        self.compound = compound
        model = compound.model
        self._base_frame, base_moments = principal_frame(model.inertias[1])
        # the compound's own root inertia is the base's (the target sits on the last joint)
        self._base_box = equivalent_box(model.inertias[1].mass, base_moments)
        target = compound.target  # its frame is principal, the moments in the given order
        self._target_box = equivalent_box(target.mass, np.asarray(target.inertia))

    @property
    def target_box(self) -> np.ndarray:
        return self._target_box

    def shapes(self, q: np.ndarray) -> list[BodyShape]:
        model, data = self.compound.model, self.compound.data
        pin.framesForwardKinematics(model, data, q)
        joints = np.array([data.oMi[j].translation for j in range(1, model.njoints)])
        ee = data.oMf[self.compound.ee_frame_id].translation
        return [
            BodyShape("base", "box", data.oMi[1] * self._base_frame, size=self._base_box),
            BodyShape("arm", "line", pin.SE3.Identity(), points=np.vstack([joints, ee])),
            BodyShape(
                "target",
                "box",
                data.oMf[self.compound.target_frame_id].copy(),
                size=self._target_box,
            ),
        ]
