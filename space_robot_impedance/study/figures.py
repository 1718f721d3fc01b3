"""The paper's Figs. 4–7 from recorded runs, as PNG files (the ``plot_figures`` tool).

* Fig. 4: end-effector linear and angular velocity in the task frame (relative to the
  base): desired (solid), case 1 (dashed), case 2 (dotted).
* Fig. 5: base position and orientation (roll, pitch, yaw): the planner's nominal
  (solid), case 1, case 2.
* Fig. 6: internal force and torque at the wrist (ee frame): nominal, case 1, case 2.
* Fig. 7: end-effector velocity in the impact case: desired (solid), impact (dashed).

Any bag may be missing; its lines are then left out. Reading is :mod:`.bag_analysis`;
this module only draws.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from .bag_analysis import RunData  # noqa: E402

STYLES = {"desired": "-", "case1": "--", "case2": ":", "impact": "--"}
LABELS = {"desired": "desired", "case1": "case (1)", "case2": "case (2)", "impact": "with impact"}
AXES = ("x", "y", "z")


def _rpy(quaternions: np.ndarray) -> np.ndarray:
    return np.array(
        [
            pin.rpy.matrixToRpy(pin.Quaternion(q).normalized().toRotationMatrix())
            for q in quaternions
        ]
    )


def _grid(title: str, rows: tuple[str, str]):
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True, constrained_layout=True)
    fig.suptitle(title)
    for j in range(3):
        axes[1, j].set_xlabel("time [s]")
    axes[0, 0].set_ylabel(rows[0])
    axes[1, 0].set_ylabel(rows[1])
    return fig, axes


def _plot6(axes, t, rows, style, label, names):
    for k in range(6):
        ax = axes[k // 3, k % 3]
        ax.plot(t, rows[:, k], style, label=label, linewidth=1.2)
        ax.set_title(names[k])
        ax.grid(True, alpha=0.3)


def _save(fig, axes, path: str) -> str:
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure_velocity(
    runs: dict[str, RunData], cases: tuple[str, ...], path: str, title: str
) -> str | None:
    present = [c for c in cases if c in runs and runs[c].has("twist")]
    if not present:
        return None
    fig, axes = _grid(title, ("linear velocity [m/s]", "angular velocity [rad/s]"))
    names = [f"v_{a}" for a in AXES] + [f"omega_{a}" for a in AXES]
    first = runs[present[0]]
    _plot6(
        axes,
        first.time["twist_desired"],
        first.data["twist_desired"],
        STYLES["desired"],
        LABELS["desired"],
        names,
    )
    for case in present:
        _plot6(
            axes,
            runs[case].time["twist"],
            runs[case].data["twist"],
            STYLES[case],
            LABELS[case],
            names,
        )
    return _save(fig, axes, path)


def _base_rows(rows: np.ndarray) -> np.ndarray:
    """(position, quaternion) rows -> (position, roll, pitch, yaw)."""
    return np.hstack([rows[:, :3], _rpy(rows[:, 3:7])])


def figure_with_nominal(
    runs: dict[str, RunData],
    series: str,
    nominal: str,
    rows: tuple[str, str],
    names: list[str],
    path: str,
    title: str,
    transform=lambda x: x,
) -> str | None:
    """Cases 1 and 2 of ``series`` with the planner's ``nominal`` (from the first case's bag)."""
    present = [c for c in ("case1", "case2") if c in runs and runs[c].has(series)]
    if not present:
        return None
    fig, axes = _grid(title, rows)
    first = runs[present[0]]
    if first.has(nominal):
        _plot6(
            axes,
            first.time[nominal],
            transform(first.data[nominal]),
            STYLES["desired"],
            "nominal (planner)",
            names,
        )
    for case in present:
        _plot6(
            axes,
            runs[case].time[series],
            transform(runs[case].data[series]),
            STYLES[case],
            LABELS[case],
            names,
        )
    return _save(fig, axes, path)


def plot_figures(runs: dict[str, RunData], out_dir: str, title: str = "") -> list[str]:
    """Write fig4..fig7 PNGs for the runs present (keys case1, case2, impact)."""
    os.makedirs(out_dir, exist_ok=True)
    prefix = f"{title}: " if title else ""
    made = [
        figure_velocity(
            runs,
            ("case1", "case2"),
            os.path.join(out_dir, "fig4_ee_velocity.png"),
            f"{prefix}Fig. 4 end-effector velocity relative to the base",
        ),
        figure_with_nominal(
            runs,
            "base",
            "base_nominal",
            ("position [m]", "orientation [rad]"),
            [f"x_b,{a}" for a in AXES] + ["roll", "pitch", "yaw"],
            os.path.join(out_dir, "fig5_base_motion.png"),
            f"{prefix}Fig. 5 position and orientation of the base",
            _base_rows,
        ),
        figure_with_nominal(
            runs,
            "wrench",
            "nominal_wrench",
            ("force [N]", "torque [N m]"),
            [f"f_{a}" for a in AXES] + [f"n_{a}" for a in AXES],
            os.path.join(out_dir, "fig6_internal_wrench.png"),
            f"{prefix}Fig. 6 internal force and torque (wrist, ee frame)",
        ),
        figure_velocity(
            runs,
            ("impact",),
            os.path.join(out_dir, "fig7_impact_velocity.png"),
            f"{prefix}Fig. 7 end-effector velocity, initial impact case",
        ),
    ]
    return [path for path in made if path]
