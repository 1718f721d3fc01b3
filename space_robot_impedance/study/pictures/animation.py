"""An animation of a recorded capture (the ``render`` tool): the chaser's base and the target
as their equivalent boxes, the arm as the polyline through its joints, in ``world``, with the
time and the end-effector's speed relative to the base overlaid. Drawn with matplotlib's
3-D axes (no GPU) and written as a GIF (Pillow) or, where ffmpeg is installed, an MP4.

Everything comes from the bag: the poses from the plant's joint states and the base
odometry, the shapes from its ``/robot_description`` (the URDF the simulator simulated,
with the target as a box link), the relative speed from the controller's task twist.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from matplotlib.animation import FFMpegWriter, PillowWriter  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from ...core.visual import TARGET_LINK, equivalent_box, principal_frame  # noqa: E402
from ..runs.bag_analysis import RunData  # noqa: E402

# the 12 edges of a unit cube's corners, indexed by their (x, y, z) sign bits
_CORNERS = np.array([[(i >> k & 1) - 0.5 for k in range(3)] for i in range(8)])
_EDGES = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]


def _target(description: str) -> tuple[np.ndarray, str]:
    """The target's box and the link it is fixed to (the end-effector), from the URDF."""
    root = ET.fromstring(description)
    box = next(
        (
            link.find("visual/geometry/box")
            for link in root.iter("link")
            if link.get("name") == TARGET_LINK
        ),
        None,
    )
    parent = next(
        (
            joint.find("parent").get("link")
            for joint in root.iter("joint")
            if joint.find("child") is not None and joint.find("child").get("link") == TARGET_LINK
        ),
        None,
    )
    if box is None or parent is None:
        raise ValueError(f"the robot description has no '{TARGET_LINK}' link with a box visual")
    return np.array([float(v) for v in box.get("size").split()]), parent


def _edges(pose: pin.SE3, size: np.ndarray) -> list[np.ndarray]:
    corners = (pose.rotation @ (_CORNERS * size).T).T + pose.translation
    return [corners[[i, j]] for i, j in _EDGES]


class CaptureFrames:
    """The shapes of a capture at each recorded state of ``run``."""

    def __init__(self, run: RunData, description: str) -> None:
        self.model = pin.buildModelFromXML(description, pin.JointModelFreeFlyer())
        self.data = self.model.createData()
        base_frame, moments = principal_frame(self.model.inertias[1])
        self.base_frame, self.base_box = (
            base_frame,
            equivalent_box(self.model.inertias[1].mass, moments),
        )
        self.target_box, ee_link = _target(description)
        self.target_id = self.model.getFrameId(TARGET_LINK)
        self.ee_id = self.model.getFrameId(ee_link)
        self.states = run.states()
        if not self.states:
            raise ValueError(f"{run.path}: no joint state with a base odometry of its stamp")
        self.speed_time = run.time.get("twist", np.zeros(0))
        twist = run.data.get("twist", np.zeros((0, 6)))
        self.speed = np.linalg.norm(twist[:, :3], axis=1) if len(twist) else np.zeros(0)

    def at(self, k: int) -> tuple[float, list[np.ndarray], np.ndarray, list[np.ndarray]]:
        """(time, base edges, arm polyline, target edges) of state ``k``."""
        t, state = self.states[k]
        q = np.concatenate([state.base_position, state.base_orientation, state.joint_positions])
        pin.framesForwardKinematics(self.model, self.data, q)
        joints = np.array([self.data.oMi[j].translation for j in range(1, self.model.njoints)])
        arm = np.vstack([joints, self.data.oMf[self.ee_id].translation])
        base = _edges(self.data.oMi[1] * self.base_frame, self.base_box)
        target = _edges(self.data.oMf[self.target_id], self.target_box)
        return t, base, arm, target

    def relative_speed(self, t: float) -> float:
        if not len(self.speed):
            return float("nan")
        return float(np.interp(t, self.speed_time, self.speed))


def render_capture(
    run: RunData,
    description: str,
    path: str | Path,
    fps: int = 10,
    frames: int = 120,
    title: str = "",
) -> str:
    """Write the animation of ``run`` to ``path`` (``.gif``, or ``.mp4`` with ffmpeg), at
    most ``frames`` frames evenly over the run; returns the path."""
    capture = CaptureFrames(run, description)
    chosen = np.unique(np.linspace(0, len(capture.states) - 1, max(2, frames)).astype(int))
    drawn = [capture.at(k) for k in chosen]
    points = np.vstack([np.vstack([*b, a, *g]) for _, b, a, g in drawn])
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    half = 0.55 * float(np.max(points.max(axis=0) - points.min(axis=0)))
    fig = plt.figure(figsize=(6.4, 5.6), dpi=80)
    ax = fig.add_subplot(projection="3d")
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=22, azim=-55)
    base_lines = [ax.plot([], [], [], color="tab:blue", linewidth=1.2)[0] for _ in _EDGES]
    target_lines = [ax.plot([], [], [], color="tab:orange", linewidth=1.2)[0] for _ in _EDGES]
    (arm_line,) = ax.plot([], [], [], "o-", color="0.2", linewidth=2.0, markersize=3)
    label = ax.text2D(0.02, 0.95, "", transform=ax.transAxes, fontsize=9, family="monospace")
    for axis, c in zip("xyz", centre, strict=True):
        getattr(ax, f"set_{axis}lim")(c - half, c + half)
        getattr(ax, f"set_{axis}label")(f"{axis} [m]")
    ax.set_title(title or Path(run.path).name, fontsize=10)
    key = fig.legend(
        handles=[
            Line2D([], [], color="tab:blue", label="chaser base (box of its mass and inertia)"),
            Line2D([], [], color="tab:orange", label="grasped target (box of its mass, inertia)"),
            Line2D([], [], color="0.2", marker="o", markersize=3, label="arm, through its joints"),
        ],
        loc="lower center",
        fontsize=8,
        frameon=False,
    )
    # the axes (panes, ticks, labels, title) and the key are the same in every frame and
    # most of a frame's drawing: drawn once into the figure's background, then only the
    # lines move
    fig.canvas.draw()
    fig.figimage(np.asarray(fig.canvas.buffer_rgba()).copy(), zorder=-1)
    key.remove()
    ax.set_axis_off()
    ax.patch.set_visible(False)
    ax.set_title("")

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = FFMpegWriter(fps=fps) if path.suffix == ".mp4" else PillowWriter(fps=fps)
    # frames grabbed directly: FuncAnimation draws each frame twice (once to show it)
    with writer.saving(fig, str(path), fig.dpi):
        for t, base, arm, target in drawn:
            for line, edge in zip(base_lines + target_lines, base + target, strict=True):
                line.set_data_3d(edge[:, 0], edge[:, 1], edge[:, 2])
            arm_line.set_data_3d(arm[:, 0], arm[:, 1], arm[:, 2])
            label.set_text(
                f"t = {t:6.2f} s   |v_ee rel. base| = {capture.relative_speed(t):.2e} m/s"
            )
            writer.grab_frame()
    plt.close(fig)
    return str(path)
