"""The paper's Figs. 4–7 from recorded runs, as PNG files (the ``plot_figures`` tool).

* Fig. 4: end-effector linear and angular velocity in the task frame (relative to the
  base): desired (solid, on top), case 1 (dashed), case 2 (dotted) -- the plant's own motion
  where the bag has its ground truth, the measured one faint behind it; below them the
  tracking error (actual − desired, norms, log scale) with the verdict's window shaded, its
  bands drawn over it and each run's judged value (RMS or max) there; the caption says
  what the verdict checks.
* Fig. 5: base position and orientation (roll, pitch, yaw): the planner's nominal
  (solid), case 1, case 2.
* Fig. 6: internal force and torque at the wrist (ee frame), as the sensor read them (its
  bias, noise, filter and delay included): nominal, case 1, case 2.
* Fig. 7: end-effector velocity in the impact case: desired (solid), impact (dashed), and
  its tracking error.

Each case has one colour and line style in every figure (:data:`STYLES`); two cases whose
lines coincide say so in the legend; a run that had timeouts, late or rejected answers,
saturated commands, stop contacts, speed-limit events or damped steps is named under the
figure with those counts (:func:`.verdict.run_events`), and with its verdict where given.
Any bag may be missing; its lines are then left out. Reading is :mod:`.bag_analysis`;
this module only draws.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from ..loop.verdict import VerdictBands, run_events  # noqa: E402
from ..runs.bag_analysis import RunData, task_errors  # noqa: E402

#: one colour and line style per line kind, the same in every figure (the paper's: solid
#: desired, dashed case 1, dotted case 2)
STYLES = {
    "desired": {"color": "black", "linestyle": "-", "linewidth": 1.0},
    "nominal": {"color": "0.5", "linestyle": "-", "linewidth": 1.0},
    "case1": {"color": "tab:blue", "linestyle": "--", "linewidth": 1.3},
    "case2": {"color": "tab:red", "linestyle": ":", "linewidth": 1.8},
    "impact": {"color": "tab:green", "linestyle": "--", "linewidth": 1.3},
}
LABELS = {
    "desired": "desired",
    "nominal": "nominal (planner)",
    "case1": "case (1)",
    "case2": "case (2)",
    "impact": "with impact",
}
CASES = ("case1", "case2", "impact")
AXES = ("x", "y", "z")
#: two series coincide when they differ by less than this fraction of their largest value
COINCIDE_RTOL = 0.01
NOTES_GID = "run-notes"
RPY_CONVENTION = (
    "roll, pitch, yaw of the base in world: R = Rz(yaw) Ry(pitch) Rx(roll) (Pinocchio's "
    "rpy, ZYX), unwrapped in time"
)


@dataclass(frozen=True)
class NominalNote:
    """What the caption of the nominal lines says: the estimated target's mass [kg] and the
    plan's duration [s]."""

    estimated_mass: float
    plan_duration: float

    def caption(self) -> str:
        return (
            "nominal (planner): the compound predicted with the estimated target "
            f"({self.estimated_mass:g} kg, the controller's parameter), not the real one, "
            "following the plan exactly; after the plan ends "
            f"(t = {self.plan_duration:g} s) it keeps moving and oscillating because it is "
            "that estimated compound. The gap to the cases is what the impedance absorbs."
        )


def _rpy(quaternions: np.ndarray) -> np.ndarray:
    angles = np.array(
        [
            pin.rpy.matrixToRpy(pin.Quaternion(q).normalized().toRotationMatrix())
            for q in quaternions
        ]
    )
    return np.unwrap(angles, axis=0)


def _base_rows(rows: np.ndarray) -> np.ndarray:
    """(position, quaternion) rows -> (position, roll, pitch, yaw)."""
    return np.hstack([rows[:, :3], _rpy(rows[:, 3:7])])


def coincide(
    t_a: np.ndarray, a: np.ndarray, t_b: np.ndarray, b: np.ndarray, rtol: float = COINCIDE_RTOL
) -> bool:
    """Whether series ``b`` (times ``t_b``) lies on ``a`` within ``rtol`` of the largest
    absolute value of either, over their common time span, column by column."""
    lo, hi = max(t_a[0], t_b[0]), min(t_a[-1], t_b[-1])
    inside = (t_a >= lo) & (t_a <= hi)
    if inside.sum() < 2:
        return False
    a = np.asarray(a)[inside]
    b_on_a = np.column_stack([np.interp(t_a[inside], t_b, b[:, k]) for k in range(b.shape[1])])
    scale = np.maximum(np.abs(a).max(axis=0), np.abs(b_on_a).max(axis=0))
    return bool(np.all(np.abs(a - b_on_a).max(axis=0) <= rtol * np.maximum(scale, 1e-300)))


def _labels(series: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, str]:
    """Legend labels; a case whose series coincides with an earlier one says so."""
    labels, cases = {}, []
    for kind, (t, rows) in series.items():
        label = LABELS[kind]
        if kind in CASES:
            for other in cases:
                if coincide(*series[other], t, rows):
                    label += f" (coincides with {LABELS[other]} within {COINCIDE_RTOL:.0%})"
                    break
            cases.append(kind)
        labels[kind] = label
    return labels


def _grid(title: str, rows: tuple[str, ...]):
    fig, axes = plt.subplots(
        len(rows), 3, figsize=(12, 2.6 + 2.0 * len(rows)), sharex=True, constrained_layout=True
    )
    fig.suptitle(title)
    for j in range(3):
        axes[-1, j].set_xlabel("time [s]")
    for i, label in enumerate(rows):
        axes[i, 0].set_ylabel(label)
    return fig, axes


def _plot6(
    axes,
    series: dict[str, tuple[np.ndarray, np.ndarray]],
    names: list[str],
    measured: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> None:
    """Six panels of ``series``; the desired and nominal lines on top of the cases, so
    that they stay visible; ``measured`` (a case's readings, where ``series`` holds the
    plant's own motion) thin and faint behind them."""
    labels = _labels(series)
    for kind, (t, rows) in series.items():
        on_top = {"zorder": 3} if kind in ("desired", "nominal") else {}
        for k in range(6):
            ax = axes[k // 3, k % 3]
            ax.plot(t, rows[:, k], label=labels[kind], **STYLES[kind], **on_top)
            ax.set_title(names[k])
            ax.grid(True, alpha=0.3)
    for kind, (t, rows) in (measured or {}).items():
        for k in range(6):
            axes[k // 3, k % 3].plot(
                t,
                rows[:, k],
                label=f"{LABELS[kind]} as measured",
                color=STYLES[kind]["color"],
                linewidth=0.5,
                alpha=0.2,
                zorder=1,
            )
    axes[0, 0].legend(loc="best", fontsize=8)


def verdict_caption(bands: VerdictBands, source: str) -> str:
    """What a verdict checks, in words, for the figures' captions."""
    return (
        f"Verdict, judged {source} over the last {bands.window:g} s of the run (shaded): "
        f"converged when the RMS of ‖v − v_d‖ ≤ {bands.twist_linear:g} m/s and of ‖ω − ω_d‖ ≤ "
        f"{bands.twist_angular:g} rad/s (the short thick lines: each run's RMS there, its largest "
        f"value for ‖p − p_d‖), the largest "
        f"‖p − p_d‖ ≤ {bands.pose_linear:g} m and rotation error ≤ {bands.pose_angular:g} rad, "
        "no joint stop, speed-limit event, saturated command or damped step, σ_min/σ_max ≥ "
        f"{bands.sigma_ratio_margin:g} throughout and momentum drift ≤ {bands.momentum_drift:g}."
    )


def _notes(
    fig,
    cases: list[str],
    runs: Mapping[str, RunData],
    verdicts: Mapping[str, Mapping] | None,
    caption: str = "",
) -> None:
    """Under the figure: each case's unclean events and verdict, then the caption."""
    lines, unclean = [], False
    for case in cases:
        verdict = (verdicts or {}).get(case)
        events = run_events(runs[case].status, verdict)
        unclean = unclean or bool(events)
        judged = ""
        if verdict is not None:
            if verdict["converged"]:
                judged = "converged"
            elif verdict.get("too_short"):
                judged = f"too short to judge ({verdict['too_short']})"
            else:
                judged = "NOT converged"
        text = "; ".join(filter(None, [judged, "unclean: " + ", ".join(events) if events else ""]))
        lines.append(f"{LABELS[case]}: {text or 'clean'}")
    fig.text(
        0.01,
        0.0,
        "\n".join([*lines, caption] if caption else lines),
        ha="left",
        va="top",
        fontsize=8,
        color="tab:red" if unclean else "0.2",
        wrap=True,
        gid=NOTES_GID,
    )


def _save(fig, path: str) -> str:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def velocity_figure(
    runs: Mapping[str, RunData],
    cases: tuple[str, ...],
    title: str,
    robot=None,
    task_frame: str = "base",
    bands: VerdictBands = VerdictBands(),
    verdicts: Mapping[str, Mapping] | None = None,
):
    """Figs. 4/7: the task-frame twist of ``cases`` with the first one's desired twist, and
    a third row with the tracking error: ‖v − v_d‖, ‖ω − ω_d‖ and ‖p − p_d‖ on a log scale
    (exact zeros left out), from the plant's state where the bag has its ground truth and
    ``robot`` is given (else as the controller measured it), with the verdict's bands. None
    without a twist."""
    present = [c for c in cases if c in runs and runs[c].has("twist")]
    if not present:
        return None
    truth = robot is not None and all(runs[c].has("true_joints") for c in present)
    source = "from the plant's state" if truth else "as the controller measured it"
    fig, axes = _grid(
        title,
        (
            f"linear velocity [m/s]\n({source})",
            f"angular velocity [rad/s]\n({source})",
            f"tracking error\n({source})",
        ),
    )
    first = runs[present[0]]
    series = {"desired": (first.time["twist_desired"], first.data["twist_desired"])}
    errors = {c: task_errors(runs[c], robot if truth else None, task_frame) for c in present}
    measured = {c: (runs[c].time["twist"], runs[c].data["twist"]) for c in present}
    if truth:  # the plant's twist: its error plus the desired twist of the same stamps
        for c, (t, twist_error, _) in errors.items():
            desired = runs[c].data["twist_desired"]
            on_t = np.column_stack(
                [np.interp(t, runs[c].time["twist_desired"], desired[:, k]) for k in range(6)]
            )
            series[c] = (t, twist_error + on_t)
    else:
        series.update(measured)
    _plot6(
        axes,
        series,
        [f"v_{a}" for a in AXES] + [f"omega_{a}" for a in AXES],
        measured if truth else None,
    )
    error_axes = (
        ("‖v − v_d‖ [m/s]", bands.twist_linear, "RMS"),
        ("‖ω − ω_d‖ [rad/s]", bands.twist_angular, "RMS"),
        ("‖p − p_d‖ [m]", bands.pose_linear, "max"),
    )
    end = max(errors[c][0][-1] for c in present)
    window = (max(end - bands.window, 0.0), end)
    for case, (t, twist_error, pose_error) in errors.items():
        values = (
            np.linalg.norm(twist_error[:, :3], axis=1),
            np.linalg.norm(twist_error[:, 3:], axis=1),
            np.linalg.norm(pose_error[:, :3], axis=1),
        )
        tail = t >= window[0]
        for ax, y, (_, _, what) in zip(axes[2], values, error_axes, strict=True):
            ax.semilogy(t, np.where(y > 0, y, np.nan), label=LABELS[case], **STYLES[case])
            judged = np.sqrt(np.mean(y[tail] ** 2)) if what == "RMS" else np.max(y[tail])
            ax.plot(
                window,
                (judged, judged),
                color=STYLES[case]["color"],
                linewidth=3.0,
                solid_capstyle="butt",
                label=f"{LABELS[case]}: its {what} in the window",
            )
    for ax, (name, band, what) in zip(axes[2], error_axes, strict=True):
        ax.axvspan(*window, color="0.92", zorder=0, label=f"verdict window ({bands.window:g} s)")
        ax.plot(
            window,
            (band, band),
            color="0.3",
            linestyle="-.",
            linewidth=1.0,
            label=f"verdict band ({what} ≤ {band:g})",
        )
        ax.set_title(name)
        ax.grid(True, which="both", alpha=0.3)
    axes[2, 0].legend(loc="best", fontsize=7)
    _notes(fig, present, runs, verdicts, verdict_caption(bands, source))
    return fig


def nominal_figure(
    runs: Mapping[str, RunData],
    series_name: str,
    nominal: str,
    rows: tuple[str, str],
    names: list[str],
    title: str,
    transform: Callable[[np.ndarray], np.ndarray] = lambda x: x,
    note: NominalNote | None = None,
    verdicts: Mapping[str, Mapping] | None = None,
    convention: str = "",
):
    """Figs. 5/6: cases 1 and 2 of ``series_name`` with the planner's ``nominal`` (from the
    first case's bag), captioned by ``note``. None without the series."""
    present = [c for c in ("case1", "case2") if c in runs and runs[c].has(series_name)]
    if not present:
        return None
    fig, axes = _grid(title, rows)
    first = runs[present[0]]
    series = {}
    if first.has(nominal):
        series["nominal"] = (first.time[nominal], transform(first.data[nominal]))
    series.update(
        {c: (runs[c].time[series_name], transform(runs[c].data[series_name])) for c in present}
    )
    _plot6(axes, series, names)
    caption = (
        note.caption()
        if note
        else "nominal (planner): the compound predicted with the estimated target, not the "
        "real one, following the plan exactly."
    )
    captions = [caption] if "nominal" in series else []
    _notes(
        fig,
        present,
        runs,
        verdicts,
        "\n".join([*captions, convention] if convention else captions),
    )
    return fig


#: the identified quantities Fig. 8 draws: (title, function of the dynamic parameters pi)
IDENTIFIED = (
    ("mass [kg]", lambda pi: pi[..., 0]),
    ("centre of mass x in ee [m]", lambda pi: pi[..., 1] / pi[..., 0]),
    ("centre of mass y in ee [m]", lambda pi: pi[..., 2] / pi[..., 0]),
    ("centre of mass z in ee [m]", lambda pi: pi[..., 3] / pi[..., 0]),
    ("Ixx about the ee origin [kg m^2]", lambda pi: pi[..., 4]),
    ("Izz about the ee origin [kg m^2]", lambda pi: pi[..., 9]),
)


def _three_sigma(value, pi: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """3 standard deviations of ``value(pi)`` per row, to first order (the gradient by
    central differences of each row's estimate)."""
    out = np.empty(len(pi))
    for k, (p, P) in enumerate(zip(pi, covariance, strict=True)):
        step = 1e-6 * np.maximum(np.abs(p), 1e-3)
        gradient = np.array(
            [
                (value(p + s) - value(p - s)) / (2 * h)
                for s, h in zip(np.diag(step), step, strict=True)
            ]
        )
        out[k] = 3 * np.sqrt(max(float(gradient @ P.reshape(10, 10) @ gradient), 0.0))
    return out


def identification_figure(runs: Mapping[str, RunData], title: str, truth=None):
    """Fig. 8 (not in the paper): the identified body against the truth over time, with a
    3-sigma band from its covariance, for the runs that recorded the estimate."""
    present = [c for c in CASES if c in runs and runs[c].has("estimate")]
    if not present:
        return None
    fig, axes = _grid(title, ("mass, centre of mass", "inertia about the ee origin"))
    for case in present:
        run = runs[case]
        t, pi = run.time["estimate"], run.data["estimate"]
        covariance = run.data.get("estimate_covariance")
        for k, (name, value) in enumerate(IDENTIFIED):
            ax = axes[k // 3, k % 3]
            y = value(pi)
            ax.plot(t, y, label=LABELS[case], drawstyle="steps-post", **STYLES[case])
            if covariance is not None and len(covariance) == len(pi):
                band = _three_sigma(value, pi, covariance)
                ax.fill_between(
                    t, y - band, y + band, step="post", color=STYLES[case]["color"], alpha=0.15
                )
            ax.set_title(name, fontsize=9)
            ax.grid(True, alpha=0.3)
    if truth is not None:
        true = np.asarray(truth.toDynamicParameters())
        for k, (_, value) in enumerate(IDENTIFIED):
            axes[k // 3, k % 3].axhline(value(true), label="truth", **STYLES["desired"])
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.text(
        0.01,
        0.0,
        "the estimate at the contact (the prior, estimated_target) and at each update; the "
        "band is 3 sigma of its covariance, to first order",
        ha="left",
        va="top",
        fontsize=8,
        color="0.2",
    )
    return fig


def plot_figures(
    runs: Mapping[str, RunData],
    out_dir: str,
    title: str = "",
    robot=None,
    task_frame: str = "base",
    note: NominalNote | None = None,
    verdicts: Mapping[str, Mapping] | None = None,
    bands: VerdictBands = VerdictBands(),
    truth=None,
) -> list[str]:
    """Write fig4..fig7 PNGs for the runs present (keys case1, case2, impact), and fig8 of
    the identified body where the runs recorded it. ``robot`` (the chaser model) lets the
    error panels use the plant's ground truth; ``verdicts`` (``Verdict.as_dict()`` per case)
    are written under the figures; ``truth`` (the target's ``pin.Inertia`` in ``ee``) is
    drawn against the estimate."""
    os.makedirs(out_dir, exist_ok=True)
    prefix = f"{title}: " if title else ""
    figures = {
        "fig4_ee_velocity.png": velocity_figure(
            runs,
            ("case1", "case2"),
            f"{prefix}Fig. 4 end-effector velocity relative to the base",
            robot,
            task_frame,
            bands,
            verdicts,
        ),
        "fig5_base_motion.png": nominal_figure(
            runs,
            "true_base" if all(run.has("true_base") for run in runs.values()) else "base",
            "base_nominal",
            ("position [m]", "orientation [rad]"),
            [f"x_b,{a}" for a in AXES] + ["roll", "pitch", "yaw"],
            f"{prefix}Fig. 5 position and orientation of the base",
            _base_rows,
            note,
            verdicts,
            RPY_CONVENTION,
        ),
        "fig6_internal_wrench.png": nominal_figure(
            runs,
            "wrench",
            "nominal_wrench",
            ("force [N]\n(the wrist reading)", "torque [N m]\n(the wrist reading)"),
            [f"f_{a}" for a in AXES] + [f"n_{a}" for a in AXES],
            f"{prefix}Fig. 6 internal force and torque (wrist, ee frame)",
            note=note,
            verdicts=verdicts,
        ),
        "fig7_impact_velocity.png": velocity_figure(
            runs,
            ("impact",),
            f"{prefix}Fig. 7 end-effector velocity, initial impact case",
            robot,
            task_frame,
            bands,
            verdicts,
        ),
        "fig8_identification.png": identification_figure(
            runs, f"{prefix}Fig. 8 the identified grasped body against the truth", truth
        ),
    }
    return [_save(fig, os.path.join(out_dir, name)) for name, fig in figures.items() if fig]
