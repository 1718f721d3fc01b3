"""Figures of a sweep's results (:mod:`.sweep`), as PNG files.

* :func:`convergence_map`: two factors on the axes; each point marked by its outcome
  (converged ●, not converged ✕, diverged ▲, refused by the planner ■ grey, error ◆ black)
  and coloured by the final error (RMS relative linear twist error over the verdict
  window, log scale). One panel per value of the sweep's categorical factors.
* :func:`error_against`: that error against one factor, one line per panel value.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from ..sweep.spec import OUTCOMES, SweepSpec  # noqa: E402

ERROR = "rms_twist_error_linear"
ERROR_LABEL = "RMS relative linear twist error, last window [m/s]"
MARKERS = {
    "converged": "o",
    "not converged": "X",
    "too short": "v",
    "diverged": "^",
    "refused": "s",
    "error": "D",
}


def numeric_columns(spec: SweepSpec) -> list[str]:
    """The scalar numeric factor columns (the axes a figure can have), in sweep order."""
    return [f.columns[0] for f in spec.factors if f.numeric]


def panel_columns(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> list[str]:
    """Categorical factors with more than one value: one panel per combination."""
    names = [f.name for f in spec.factors if len(f.columns) == 1 and not f.numeric]
    return [n for n in names if len({str(r[n]) for r in rows}) > 1]


def _label(spec: SweepSpec, column: str) -> str:
    factor = next((f for f in spec.factors if column in f.columns), None)
    unit = factor.unit if factor is not None else ""
    return f"{column} [{unit}]" if unit else column


def _panels(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> list[tuple[str, list[dict]]]:
    names = panel_columns(spec, rows)
    if not names:
        return [("", list(rows))]
    values = [sorted({str(r[n]) for r in rows}) for n in names]
    panels = []
    for combo in itertools.product(*values):
        chosen = [
            r for r in rows if all(str(r[n]) == v for n, v in zip(names, combo, strict=True))
        ]
        if chosen:
            panels.append(
                (", ".join(f"{n} = {v}" for n, v in zip(names, combo, strict=True)), chosen)
            )
    return panels


def _scale(ax_set, values: Sequence[float]) -> None:
    positive = [v for v in values if v > 0]
    if len(positive) == len(values) and positive and max(positive) / min(positive) >= 20:
        ax_set("log")


def _error_norm(rows: Sequence[dict[str, Any]]) -> LogNorm:
    errors = [r[ERROR] for r in rows if isinstance(r.get(ERROR), float) and r[ERROR] > 0]
    if not errors:
        return LogNorm(1e-6, 1.0)
    low, high = min(errors), max(errors)
    return LogNorm(low, high if high > low else low * 10)


def _outcome_handles(rows: Sequence[dict[str, Any]], outcomes=OUTCOMES) -> list[Line2D]:
    """Grey legend markers of the outcomes present in ``rows``."""
    return [
        Line2D([], [], marker=MARKERS[o], linestyle="", color="0.3", label=o)
        for o in outcomes
        if any(r["outcome"] == o for r in rows)
    ]


def _outcome_legend(ax, rows: Sequence[dict[str, Any]]) -> None:
    ax.legend(handles=_outcome_handles(rows), loc="best", fontsize=8, framealpha=0.8)


def convergence_map(
    spec: SweepSpec, rows: Sequence[dict[str, Any]], x: str, y: str, path: str | Path
) -> str:
    """The outcome of every point over factors ``x`` and ``y``; returns the file written."""
    panels = _panels(spec, rows)
    columns = min(len(panels), 3)
    lines = math.ceil(len(panels) / columns)
    fig, axes = plt.subplots(
        lines,
        columns,
        figsize=(5.2 * columns + 1.0, 4.2 * lines),
        squeeze=False,
        constrained_layout=True,
    )
    norm = _error_norm(rows)
    mappable = None
    for ax, (title, chosen) in zip(axes.flat, panels, strict=False):
        for outcome in OUTCOMES:
            these = [r for r in chosen if r["outcome"] == outcome]
            if not these:
                continue
            xs, ys = [r[x] for r in these], [r[y] for r in these]
            if outcome in ("refused", "error"):
                color = "0.6" if outcome == "refused" else "black"
                ax.scatter(xs, ys, marker=MARKERS[outcome], c=color, s=60, zorder=3)
            else:
                errors = [max(r[ERROR], norm.vmin) for r in these]
                mappable = ax.scatter(
                    xs,
                    ys,
                    marker=MARKERS[outcome],
                    c=errors,
                    cmap="viridis",
                    norm=norm,
                    s=70,
                    edgecolors="black",
                    linewidths=0.5,
                    zorder=3,
                )
        _scale(ax.set_xscale, [r[x] for r in rows])
        _scale(ax.set_yscale, [r[y] for r in rows])
        ax.set_xlabel(_label(spec, x))
        ax.set_ylabel(_label(spec, y))
        ax.set_title(title or spec.name, fontsize=10)
        ax.grid(True, alpha=0.3, which="both")
        _outcome_legend(ax, chosen)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    if mappable is not None:
        fig.colorbar(mappable, ax=axes.ravel().tolist(), label=ERROR_LABEL, shrink=0.9)
    fig.suptitle(f"{spec.name}: convergence over {x} and {y}\n({len(rows)} points)", fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def error_against(
    spec: SweepSpec, rows: Sequence[dict[str, Any]], x: str, path: str | Path
) -> str:
    """The final error of every point against factor ``x``; returns the file written."""
    fig, ax = plt.subplots(figsize=(7.5, 4.8), constrained_layout=True)
    # a line through the points that differ only in x (a grid's other factors held); none
    # where nothing is held (Monte Carlo draws)
    others = [c for f in spec.factors for c in f.columns if c != x]
    for index, (title, chosen) in enumerate(_panels(spec, rows)):
        color = f"C{index}"
        ran = [r for r in chosen if isinstance(r.get(ERROR), float)]
        lines: dict[tuple, list[dict]] = {}
        for row in ran:
            lines.setdefault(tuple(str(row[c]) for c in others), []).append(row)
        for line in lines.values():
            if len(line) > 1:
                line.sort(key=lambda r: r[x])
                ax.plot([r[x] for r in line], [r[ERROR] for r in line], color=color, alpha=0.4)
        ax.plot([], [], color=color, label=title or None)
        for outcome in ("converged", "not converged", "too short", "diverged"):
            these = [r for r in ran if r["outcome"] == outcome]
            ax.scatter(
                [r[x] for r in these],
                [r[ERROR] for r in these],
                marker=MARKERS[outcome],
                color=color,
                s=45,
                zorder=3,
            )
    ax.set_yscale("log")
    _scale(ax.set_xscale, [r[x] for r in rows])
    ax.axhline(spec.bands.twist_linear, color="red", linewidth=0.8, linestyle="--")
    ax.annotate(
        "verdict band",
        (0.01, spec.bands.twist_linear),
        xycoords=("axes fraction", "data"),
        fontsize=8,
        color="red",
        va="bottom",
    )
    ax.set_xlabel(_label(spec, x))
    ax.set_ylabel(ERROR_LABEL)
    ax.set_title(f"{spec.name}: final error against {x} ({len(rows)} points)", fontsize=10)
    ax.grid(True, alpha=0.3, which="both")
    handles, _ = ax.get_legend_handles_labels()
    ran = ("converged", "not converged", "too short", "diverged")
    ax.legend(handles=handles + _outcome_handles(rows, ran), fontsize=8, loc="best")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def sweep_figures(
    spec: SweepSpec,
    rows: Sequence[dict[str, Any]],
    out_dir: str | Path,
    maps: Sequence[tuple[str, str]] | None = None,
) -> list[str]:
    """The default figures: a convergence map for each pair of the first four numeric
    factors (or for ``maps``), and the error against each numeric factor."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    numeric = numeric_columns(spec)
    if maps is None:
        maps = list(itertools.combinations(numeric[:4], 2))
    written = [
        convergence_map(spec, rows, x, y, out_dir / f"map_{_file(x)}__{_file(y)}.png")
        for x, y in maps
    ]
    written += [
        error_against(spec, rows, x, out_dir / f"error_vs_{_file(x)}.png") for x in numeric
    ]
    return written


def _file(column: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in column)
