"""``envelope_report``: the robustness envelope around recommended/case1, realistic sensor.

    envelope_report [--table envelope|cases] [--duration 35] [--jobs 2] [--json FILE]
                    [--only NAME ...]

``envelope``: one factor at a time around recommended/case1 with the realistic sensor
(docs/design.md, "Envelope"); ``cases``: the paper's cases with each sensor profile (use
``--duration 60``). Each row is run in-process and judged by the verdict, or refused by the
planner before it runs. Prints a markdown table; exit
status 0 when every row converged or was refused, 1 when one ran and did not converge.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor

from ..study.loop.envelope import CASES, ENVELOPE, EnvelopeResult, run_row
from .cli import tool_parser


def _row(result: EnvelopeResult) -> str:
    if result.refusal is not None:
        return f"| {result.row.name} | refused | – | – | – | – | – | {result.refusal} |"
    c = {criterion.name: criterion.value for criterion in result.verdict.criteria}
    failed = ", ".join(result.verdict.failed) or result.verdict.why_diverged or ""
    return (
        f"| {result.row.name} | {result.outcome} | {result.plan_duration:g} s | "
        f"{c['rms_twist_error_linear']:.2g}, {c['rms_twist_error_angular']:.2g} | "
        f"{c['max_pose_error_linear']:.2g}, {c['max_pose_error_angular']:.2g} | "
        f"{c['min_sigma_ratio']:.3f} | {'stable' if result.report_stable else 'unstable'} | "
        f"{failed} |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("envelope_report", __doc__)
    parser.add_argument("--table", choices=("envelope", "cases"), default="envelope")
    parser.add_argument("--duration", type=float, default=35.0, help="seconds per run")
    parser.add_argument("--jobs", type=int, default=2, help="runs in parallel")
    parser.add_argument("--json", help="write every criterion of every row here")
    parser.add_argument("--only", nargs="+", help="rows whose name contains one of these")
    args = parser.parse_args(argv)
    table = ENVELOPE if args.table == "envelope" else CASES
    rows = [r for r in table if not args.only or any(word in r.name for word in args.only)]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(run_row, rows, [args.duration] * len(rows)))
    print(
        "| row | outcome | plan | RMS twist error [m/s, rad/s] | max pose error [m, rad] "
        "| min σ ratio | stability report | failed / why |"
    )
    print("|---|---|---:|---:|---:|---:|---|---|")
    for result in results:
        print(_row(result))
    if args.json:
        with open(args.json, "w") as out:
            json.dump(
                [
                    {
                        "row": r.row.name,
                        "outcome": r.outcome,
                        "refusal": r.refusal,
                        "plan_duration": r.plan_duration,
                        "report_stable": r.report_stable,
                        "verdict": r.verdict.as_dict() if r.verdict else None,
                    }
                    for r in results
                ],
                out,
                indent=2,
            )
    return 1 if any(r.outcome == "NOT converged" for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
