"""``run_scenarios``: the paper's simulation study over ROS topics, recorded and plotted.

    run_scenarios --out runs/study [--duration 60] [--scenarios paper/case1 recommended/impact ...]
                  [--jobs 2] [--capture-frames 100]

For each scenario it starts ``free_floating_sim``, ``impedance_controller`` and
``bag_recorder`` as separate processes, the way ``ros2 run`` does (the installed
executables with ``--ros-args --params-file``), runs the pre-contact phase
(``grasp.contact_time``) and then ``--duration`` seconds of simulation time from the contact in
lock-step, stops them cleanly (recorder first, so the bag holds every message),
and leaves in ``<out>/<family>_<case>/``: the parameter files used, the bag, the nodes'
logs and ``capture.gif`` (rendered as the run ends, while the others go on). ``--jobs``
scenarios run at once, each in its own ROS domain (``ROS_DOMAIN_ID``, the next, ...): a
lock-step run waits on its messages' latency more than it computes, so two share two cores
well, and lock-step makes each bag the same whatever the load. Then the figures of each family
(``<out>/figures/<family>/``), ``summary.json`` and the results table (``results.md``).

The paper's Figs. 4–7 were made without force measurement, so ``config/paper.yaml`` sets
``force_feedback: false`` and ``config/recommended.yaml`` ``true``; ``--force-feedback
on|off`` overrides the family file. A child that dies makes the run fail with
its output; nothing waits without a deadline.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import math
import os
import shutil
import signal
import sys
import time
from pathlib import Path

from ..params.scenarios import FAMILIES, SENSOR_PROFILES, parse_scenario, scenario_files
from ..params.schema import ParameterError
from ..ros.runner import (
    ALL_SCENARIOS,
    DEFAULT_JOBS,
    MAX_DOMAIN_ID,
    MAX_JOBS,
    UNCLEAN,
    RunFailed,
    StudyRequest,
    results_table,
    run_all,
)
from ..study.loop.closed_loop import configs_from_files
from ..study.runs.scenario_launch import FORCE_FEEDBACK_CHOICES, RUN_CPU_DMA_LATENCY
from .cli import tool_parser
from .plot_figures import figures_of_runs

#: the file run_scenarios leaves in every --out folder it makes: --overwrite removes only those
STUDY_MARK = ".run_scenarios-study"


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def refusal_to_remove(out: str) -> str | None:
    """Why ``--overwrite`` must not remove the folder ``out``, or None when it may: it is the
    working directory, a parent of it or the home directory, or run_scenarios did not make
    it (it has no :data:`STUDY_MARK`)."""
    path = Path(out).resolve()
    here = Path.cwd().resolve()
    if path == here or path in here.parents:
        return "it is the working directory or a folder above it"
    if path == Path.home().resolve():
        return "it is the home directory"
    if not (path / STUDY_MARK).is_file():
        return f"run_scenarios did not make it (it has no {STUDY_MARK})"
    return None


def build_parser() -> argparse.ArgumentParser:
    """The command line (``launch/scenario.launch.py``'s arguments match it)."""
    parser = tool_parser("run_scenarios", __doc__)
    parser.add_argument(
        "--out",
        default=None,
        help="output folder (default: a new runs/study-<date>-<time>)",
    )
    parser.add_argument(
        "--duration", type=float, default=60.0, help="simulation time per scenario [s]"
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=ALL_SCENARIOS,
        metavar="FAMILY/CASE",
        help="the scenarios to run",
    )
    parser.add_argument(
        "--force-feedback",
        choices=FORCE_FEEDBACK_CHOICES,
        default="family",
        help="family: as the family file says (paper off, as in the paper's figures; "
        "recommended on)",
    )
    parser.add_argument("--no-record", action="store_true", help="no bag, no figures (benchmarks)")
    parser.add_argument(
        "--capture-frames",
        type=int,
        default=100,
        help="frames of each run's capture.gif, rendered as the run ends (0: none; "
        "default: %(default)s)",
    )
    parser.add_argument(
        "--sensor",
        choices=SENSOR_PROFILES,
        default="realistic",
        help="sensor profile layered last (config/sensor_<name>.yaml); 'ideal' is the "
        "paper's assumption",
    )
    parser.add_argument(
        "--params-file",
        dest="params_files",
        action="append",
        default=[],
        metavar="FILE",
        help="a parameter file of yours (your arm, your target), layered after each "
        "scenario's files; repeatable, in order",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="remove an existing --out folder first, if run_scenarios made it",
    )
    parser.add_argument(
        "--cpu-dma-latency",
        type=int,
        default=RUN_CPU_DMA_LATENCY,
        metavar="US",
        help="the CPUs' wake-up latency both nodes hold [µs]: 0 keeps idle CPUs polling between "
        "lock-step steps (needs write access to /dev/cpu_dma_latency, else each node warns); "
        "-1 = leave the system alone (default: %(default)s)",
    )
    parser.add_argument(
        "--composed",
        action="store_true",
        help="each scenario's simulator, controller and recorder as nodes of one process "
        "(the composed executable): the same topics and bags, no wake-up of another process "
        "per message",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=DEFAULT_JOBS,
        help="scenarios run at once, each in its own ROS domain (ROS_DOMAIN_ID, ROS_DOMAIN_ID "
        "+ 1, ...); lock-step gives the same bags whatever the load (default: %(default)s)",
    )
    return parser


def request_from_args(args: argparse.Namespace) -> StudyRequest:
    """The :class:`StudyRequest` of a parsed command line."""
    return StudyRequest(
        scenarios=tuple(args.scenarios),
        out=args.out,
        duration=args.duration,
        force_feedback={"on": True, "off": False, "family": None}[args.force_feedback],
        record=not args.no_record,
        sensor=args.sensor,
        capture_frames=args.capture_frames,
        cpu_dma_latency=args.cpu_dma_latency,
        jobs=args.jobs,
        params_files=tuple(args.params_files),
        composed=args.composed,
    )


def main(argv: list[str] | None = None) -> int:
    faulthandler.enable()  # a crash in an extension prints every thread's Python stack
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = time.strftime("runs/study-%Y%m%d-%H%M%S")
    try:
        for name in args.scenarios:
            family, case = parse_scenario(name)
            if args.params_files:  # checked as the nodes will check them, before anything runs
                files = [*scenario_files(family, case, args.sensor), *args.params_files]
                configs_from_files(files)
    except (ParameterError, ValueError, OSError) as error:
        parser.error(str(error))
    if not (math.isfinite(args.duration) and args.duration > 0):
        parser.error(f"--duration {args.duration:g}: must be a positive number of seconds")
    first = os.environ.get("ROS_DOMAIN_ID", "0")
    if args.capture_frames < 0:
        parser.error(f"--capture-frames {args.capture_frames}: must be >= 0")
    if not 1 <= args.jobs <= MAX_JOBS:
        parser.error(f"--jobs {args.jobs}: must be 1 to {MAX_JOBS}")
    if not (first.isdigit() and int(first) + args.jobs - 1 <= MAX_DOMAIN_ID):
        parser.error(
            f"ROS_DOMAIN_ID={first!r} with --jobs {args.jobs}: the runs need domains "
            f"{first} to {first}+{args.jobs - 1}, at most {MAX_DOMAIN_ID}"
        )
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        parser.error(f"--out {args.out} is a file, not a folder")
    if os.path.isdir(args.out) and os.listdir(args.out):
        if not args.overwrite:
            parser.error(
                f"--out {args.out} exists and is not empty: its bags and figures would mix "
                "with this run's (give --overwrite to replace it, or another folder)"
            )
        why = refusal_to_remove(args.out)
        if why is not None:
            parser.error(f"--overwrite will not remove --out {args.out}: {why}")
        shutil.rmtree(args.out)
    os.makedirs(args.out, exist_ok=True)
    Path(args.out, STUDY_MARK).write_text("made by run_scenarios: --overwrite may remove it\n")
    # SIGTERM takes the SIGINT path: children stopped, bags closed, exit 130
    signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        results, runs = run_all(request_from_args(args))
    except RunFailed as error:
        print(f"\nrun_scenarios: FAILED: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("\nrun_scenarios: interrupted", file=sys.stderr)
        return 130
    if not args.no_record:
        for family in FAMILIES:
            of_family = [r for r in results if r["family"] == family]
            if of_family:
                for path in figures_of_runs(
                    {r["case"]: runs[r["scenario"]] for r in of_family},
                    of_family[0]["parameter_files"],
                    os.path.join(args.out, "figures", family),
                    family,
                    {r["case"]: r["verdict"] for r in of_family},
                ):
                    print(path)
        for result in results:
            if "capture" in result:
                print(result["capture"])
    with open(os.path.join(args.out, "summary.json"), "w") as handle:
        json.dump(results, handle, indent=2)
    table = results_table(results)
    with open(os.path.join(args.out, "results.md"), "w") as handle:
        handle.write(table + "\n")
    print(table)
    unclean = [r["scenario"] for r in results if any(r.get(name, 0) for name in UNCLEAN)]
    if unclean:
        print(
            f"run_scenarios: not clean (zero-torque or rejected steps, lost messages): {unclean}",
            file=sys.stderr,
        )
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
