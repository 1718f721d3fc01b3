"""``envelope_report``: the robustness envelope around recommended/case1, realistic sensor.

    envelope_report [--table envelope|cases|identification] [--duration 35] [--jobs 2]
                    [--seeds N] [--controls live dead frozen ideal] [--json FILE]
                    [--only NAME ...]

``envelope``: one factor at a time around recommended/case1 with the realistic sensor
(docs/design.md, "Envelope"); ``cases``: the paper's cases with each sensor profile (use
``--duration 60``); ``identification``: the targets and tumbles the identification is held
to (docs/design.md, "Identification"). Each row is run in-process, over ``--seeds`` noise
seeds (1 to N; 0 = the profile's own) and under each of ``--controls`` (``dead``: the wrist
reads its tare value; ``frozen``: the estimate stays the prior; ``ideal``: the exact
sensor), judged by the verdict, or refused by the planner before it runs. Prints a markdown
table, one line per row and control: the count converged, the identified body against the
truth (mass, centre of mass, principal moments, the mean NEES and its 95 % interval) and
the RMS impedance residual over the verdict's window. Exit status 0 when every run
converged or was refused, 1 when one ran and did not converge.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ..study.loop.envelope import (
    CASES,
    CONTROLS,
    ENVELOPE,
    IDENTIFICATION,
    EnvelopeResult,
    run_row,
)
from .cli import tool_parser

TABLES = {"envelope": ENVELOPE, "cases": CASES, "identification": IDENTIFICATION}
ERRORS = (
    "rms_twist_error_linear",
    "rms_twist_error_angular",
    "max_pose_error_linear",
    "max_pose_error_angular",
)


def nees_interval(runs: int, dof: int = 10, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % interval of the mean of ``runs`` chi-square(``dof``) draws (Wilson–Hilferty's
    approximation of the chi-square quantiles of ``runs * dof`` degrees of freedom)."""
    k = runs * dof
    a = 2.0 / (9.0 * k)
    return tuple(k * (1 - a + s * z * math.sqrt(a)) ** 3 / runs for s in (-1.0, 1.0))


def _line(name: str, control: str, results: Sequence[EnvelopeResult]) -> str:
    """One table line of a row under a control: over its seeds, the count converged, the worst
    of each error criterion, the identified body against the truth, the residual."""
    refused = [r for r in results if r.refusal is not None]
    if refused:
        return f"| {name} | {control} | refused | – |" + " – |" * 9 + f" {refused[0].refusal} |"
    converged = sum(r.verdict.converged for r in results)
    counts = f"{converged}/{len(results)} converged" if len(results) > 1 else results[0].outcome
    worst = {
        n: max(c.value for r in results for c in r.verdict.criteria if c.name == n) for n in ERRORS
    }
    sigma = min(
        c.value for r in results for c in r.verdict.criteria if c.name == "min_sigma_ratio"
    )
    stable = sum(bool(r.report_stable) for r in results)
    report = "stable" if stable == len(results) else f"{stable}/{len(results)} stable"
    failed = sorted(
        {w for r in results for w in (r.verdict.failed or [r.verdict.why_diverged]) if w}
        | {r.verdict.too_short for r in results if r.verdict.too_short}
    )
    head = (
        f"| {name} | {control} | {counts} | {results[0].plan_duration:g} s | "
        f"{worst['rms_twist_error_linear']:.2g}, {worst['rms_twist_error_angular']:.2g} | "
        f"{worst['max_pose_error_linear']:.2g}, {worst['max_pose_error_angular']:.2g} | "
        f"{sigma:.3f} | {report} |"
    )
    residual = np.median([r.residual_rms for r in results])
    why = ", ".join(failed)
    found = [r.identification for r in results if r.identification is not None]
    if not found:
        return f"{head} – | – | – | – | {residual:.2g} | {why} |"
    mass = np.array([f.mass_error for f in found]) * 100
    com = max(f.com_error for f in found) * 1000
    moments = max(max(abs(e) for e in f.moment_errors) for f in found) * 100
    nees = np.array([f.nees for f in found])
    low, high = nees_interval(len(found))
    spread = f"{mass.mean():+.1f} ± {mass.std():.1f}, " if len(found) > 1 else ""
    return (
        f"{head} {spread}{mass[np.argmax(np.abs(mass))]:+.1f} | {com:.0f} | {moments:.0f} | "
        f"{nees.mean():.1f} ({low:.1f}–{high:.1f}) | {residual:.2g} | {why} |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("envelope_report", __doc__)
    parser.add_argument("--table", choices=tuple(TABLES), default="envelope")
    parser.add_argument("--duration", type=float, default=35.0, help="seconds per run")
    parser.add_argument("--jobs", type=int, default=2, help="runs in parallel")
    parser.add_argument(
        "--seeds", type=int, default=0, help="noise seeds 1..N per row (0: the profile's)"
    )
    parser.add_argument(
        "--controls", nargs="+", choices=tuple(CONTROLS), default=["live"], help="per row"
    )
    parser.add_argument("--json", help="write every criterion of every run here")
    parser.add_argument("--only", nargs="+", help="rows whose name contains one of these")
    args = parser.parse_args(argv)
    if args.seeds < 0:
        parser.error(f"--seeds {args.seeds}: must be >= 0")
    rows = [r for r in TABLES[args.table] if not args.only or any(w in r.name for w in args.only)]
    seeds = list(range(1, args.seeds + 1)) if args.seeds else [None]
    runs = [(row, control, seed) for row in rows for control in args.controls for seed in seeds]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(
            pool.map(
                run_row,
                [row for row, _, _ in runs],
                [args.duration] * len(runs),
                [seed for _, _, seed in runs],
                [control for _, control, _ in runs],
            )
        )
    print(
        "| row | control | outcome | plan | RMS twist error, worst [m/s, rad/s] | max pose "
        "error, worst [m, rad] | min σ ratio | stability report | identified mass error [%] "
        "(mean ± std, worst) | centre of mass error, worst [mm] | principal moment error, "
        "worst [%] | NEES mean (95 % interval) | RMS residual, median [N] | failed / why |"
    )
    print("|---|---|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---|")
    for row in rows:
        for control in args.controls:
            chosen = [r for r in results if r.row.name == row.name and r.control == control]
            print(_line(row.name, control, chosen))
    if args.json:
        with open(args.json, "w") as out:
            json.dump([_record(r) for r in results], out, indent=2)
    ran = [r for r in results if r.refusal is None]
    return 0 if all(r.verdict.converged for r in ran) else 1


def _record(r: EnvelopeResult) -> dict:
    return {
        "row": r.row.name,
        "control": r.control,
        "seed": r.seed,
        "outcome": r.outcome,
        "refusal": r.refusal,
        "plan_duration": r.plan_duration,
        "report_stable": r.report_stable,
        "residual_rms": r.residual_rms,
        "identification": r.identification.as_dict() if r.identification else None,
        "verdict": r.verdict.as_dict() if r.verdict else None,
    }


if __name__ == "__main__":
    sys.exit(main())
