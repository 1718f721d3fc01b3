"""``sweep``: a parameter sweep or Monte Carlo of closed-loop runs on Dask, with a convergence map.

    sweep SWEEP.yaml [--out DIR] [--scheduler tcp://HOST:8786 | --workers N | --serial]
                     [--resume | --overwrite] [--limit N] [--duration S]
                     [--map X Y ...] [--no-progress]

Every point of the sweep file (its format: :mod:`space_robot_impedance.study.sweep`) is
checked first; a bad name or value stops the sweep before anything runs (exit status 2).
Each point then runs in-process (no ROS), in parallel on a Dask ``LocalCluster`` of one
single-threaded worker per core, or on the scheduler given, and its row is appended to
``DIR/results.csv`` as it finishes. ``--resume`` skips the points already there, so an
interrupted sweep (Ctrl-C, a lost machine) continues where it stopped. At the end:
``DIR/summary.md`` (outcome counts) and the figures ``DIR/map_*.png`` and
``DIR/error_vs_*.png``. ``sweep SWEEP.yaml --resume`` on a finished sweep only redraws.
Exit status 0 when every point ran (whatever their verdicts), 1 when one raised or the
sweep was interrupted, 2 for a bad sweep file.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
from dataclasses import replace
from pathlib import Path

from ..study.sweep.client import run_sweep
from ..study.sweep.results import summary_table
from ..study.sweep.spec import HEAD_COLUMNS, SweepError, load_sweep
from .cli import tool_parser


def _parser() -> argparse.ArgumentParser:
    parser = tool_parser("sweep", __doc__)
    parser.add_argument("sweep_file", help="the sweep file (YAML), e.g. config/sweeps/*.yaml")
    parser.add_argument("--out", help="output directory (default runs/sweeps/<sweep name>)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="address of a Dask scheduler (tcp://host:8786)")
    where.add_argument(
        "--workers", type=int, help="LocalCluster worker processes (default: cores)"
    )
    where.add_argument("--serial", action="store_true", help="run the points in this process")
    again = parser.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="skip points already in the results")
    again.add_argument("--overwrite", action="store_true", help="start the results afresh")
    parser.add_argument("--limit", type=int, help="run at most this many of the remaining points")
    parser.add_argument("--duration", type=float, help="override the sweep's seconds per point")
    parser.add_argument(
        "--map",
        nargs=2,
        action="append",
        metavar=("X", "Y"),
        help="a convergence map of these two factors (repeatable; default: each pair)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        spec = load_sweep(args.sweep_file)
        if args.duration is not None:
            if not args.duration > 0:
                raise SweepError(f"--duration = {args.duration}: must be > 0")
            spec = replace(spec, duration=args.duration)
        if args.workers is not None and args.workers < 1:
            raise SweepError(f"--workers = {args.workers}: must be >= 1")
        if args.limit is not None and args.limit < 0:
            raise SweepError(f"--limit = {args.limit}: must be >= 0")
        points = spec.points()  # every point checked before anything runs
        columns = set(spec.columns)
        for x, y in args.map or []:
            for name in (x, y):
                if name not in columns:
                    raise SweepError(f"--map {x} {y}: '{name}' is not a column of this sweep")
    except SweepError as error:
        print(f"sweep: {error}", file=sys.stderr)
        return 2
    out = Path(args.out or Path("runs") / "sweeps" / spec.name)
    results = out / "results.csv"
    if results.exists() and not (args.resume or args.overwrite):
        print(
            f"sweep: {results} exists: --resume to continue it, --overwrite to start afresh",
            file=sys.stderr,
        )
        return 2
    if out.exists() and not out.is_dir():
        print(f"sweep: --out {out} is a file: give a folder for the results", file=sys.stderr)
        return 2
    if results.exists() and args.overwrite and not _is_results_file(results):
        print(
            f"sweep: --overwrite will not replace {results}: it is no sweep's results file "
            f"(its first column is not '{HEAD_COLUMNS[0]}')",
            file=sys.stderr,
        )
        return 2
    out.mkdir(parents=True, exist_ok=True)
    if Path(args.sweep_file).resolve() != (out / "sweep.yaml").resolve():
        shutil.copyfile(args.sweep_file, out / "sweep.yaml")
    where = args.scheduler or (
        "serial" if args.serial else f"LocalCluster, {args.workers or 'all'} workers"
    )
    print(f"sweep {spec.name}: {len(points)} points of {spec.duration:g} s ({where}) -> {results}")
    try:
        run = run_sweep(
            spec,
            results,
            scheduler=args.scheduler,
            workers=args.workers,
            serial=args.serial,
            resume=args.resume,
            limit=args.limit,
            progress=not args.no_progress,
        )
    except SweepError as error:
        print(f"sweep: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\nsweep: interrupted; the finished points are in {results}: rerun with --resume")
        return 1
    from ..study.pictures.sweep_plots import sweep_figures

    rows = run.rows
    summary = summary_table(rows, spec)
    rate = 60.0 * run.ran / run.wall_time if run.ran else 0.0
    summary += (
        f"\n\n{run.ran} points run now ({rate:.2f} points/min, {run.wall_time:.0f} s), "
        f"{run.skipped} already done; {len(points) - len(rows)} left."
    )
    (out / "summary.md").write_text(summary + "\n")
    print(summary)
    figures = sweep_figures(
        spec, rows, out, maps=[tuple(m) for m in args.map] if args.map else None
    )
    for path in figures:
        print(f"wrote {path}")
    errors = sum(r["outcome"] == "error" for r in rows)
    unfinished = len(rows) < len(points) and args.limit is None
    return 1 if errors or unfinished else 0


def _is_results_file(path: Path) -> bool:
    """A results file a sweep wrote: a text file whose header starts with its columns."""
    try:
        with path.open(newline="") as handle:
            header = next(csv.reader(handle), [])
    except (OSError, UnicodeDecodeError, csv.Error):
        return False
    return header[: len(HEAD_COLUMNS)] == list(HEAD_COLUMNS)


if __name__ == "__main__":
    sys.exit(main())
