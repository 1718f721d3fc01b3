"""``plot_figures``: the paper's Figs. 4–7 from recorded bags, as PNG files.

plot_figures --case1 BAG --case2 BAG --impact BAG --out DIR [--overwrite] [--title TEXT]
             [--contact-time S] [--params-file FILE ...]

It never replaces the figures of an earlier plot in ``--out`` without ``--overwrite``, nor
with it a ``fig*.png`` that is no PNG.

Time counts from the contact: the pre-contact phase (``grasp.contact_time``) is left out.
The parameter files (by default the package's common.yaml; a run folder of
``run_scenarios`` holds the ones it used) give the chaser model for the error panels'
ground truth, the task frame, the estimated target and plan of the nominal's caption, and
the true target, with which each run is judged by every criterion of the verdict and the
verdict written under its figures.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rosbags.highlevel import AnyReaderError
from rosbags.rosbag2 import ReaderError

from ..params.controller import PlanRefused
from ..params.resources import config_path
from ..params.schema import ParameterError, load_parameter_files
from ..study.loop.closed_loop import configs_from_files
from ..study.pictures.figures import NominalNote, plot_figures
from ..study.runs.bag_analysis import BagError, RunData, judge_run, read_run
from ..topics import SIM_NODE
from .cli import refusal_to_replace, tool_parser


def figures_of_runs(
    runs: dict[str, RunData],
    files: list[str],
    out: str,
    title: str = "",
    verdicts: dict[str, dict] | None = None,
) -> list[str]:
    """Figs. 4–7 of ``runs`` (by case) with the plant and controller of ``files`` (layered
    in order), each run judged by every criterion of the verdict unless its ``verdicts``
    (``Verdict.as_dict()`` by case) are given. The nominal's caption is left out when the
    planner refuses the plan."""
    sim, config = configs_from_files(files)
    task_frame = config.values["task_frame"]
    try:
        note = NominalNote(config.estimated_target.mass, config.make_plan().duration)
    except PlanRefused:
        note = None
    if verdicts is None:
        verdicts = {
            case: judge_run(
                run,
                sim.robot,
                sim.target,
                run.status,
                float(run.time[run.plant_joints][-1]),
                config.values["singularity_threshold"],
                task_frame=task_frame,
                plan_duration=0.0 if note is None else note.plan_duration,
            ).as_dict()
            for case, run in runs.items()
            if run.has(run.plant_joints) and run.has(run.plant_base) and run.has("pose_desired")
        }
    return plot_figures(
        runs, out, title, sim.robot, task_frame, note, verdicts, truth=sim.target.inertia_in_ee()
    )


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("plot_figures", __doc__)
    for case in ("case1", "case2", "impact"):
        parser.add_argument(f"--{case}", help=f"rosbag2 directory of the {case} run")
    parser.add_argument("--out", required=True, help="folder for the PNG files")
    parser.add_argument(
        "--overwrite", action="store_true", help="replace figures of an earlier plot in --out"
    )
    parser.add_argument("--title", default="", help="prefix of the figure titles")
    parser.add_argument(
        "--contact-time",
        type=float,
        default=None,
        help="sim time of the grasp in the bags [s] (default: grasp.contact_time of the "
        "parameter files)",
    )
    parser.add_argument(
        "--params-file",
        action="append",
        default=None,
        metavar="FILE",
        help="the runs' parameter files, layered in order (repeat; default: the package's "
        "common.yaml)",
    )
    args = parser.parse_args(argv)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        parser.error(f"--out {args.out} is a file: give a folder for the figures")
    earlier = sorted(out.glob("fig*.png")) if out.is_dir() else []
    if earlier and not args.overwrite:
        parser.error(
            f"--out {args.out} holds figures already ({earlier[0].name}, ...): give "
            "--overwrite to replace them, or another --out"
        )
    for path in earlier:
        why = refusal_to_replace(path)
        if why:
            parser.error(f"--overwrite will not replace {path}: {why}")
    files = args.params_file or [config_path("common.yaml")]
    for path in files:
        if not Path(path).is_file():
            parser.error(f"--params-file {path}: no such file")
    contact_time = args.contact_time
    if contact_time is None:
        contact_time = load_parameter_files(files, SIM_NODE).get("grasp.contact_time", 0.0)
    bags = {
        case: getattr(args, case) for case in ("case1", "case2", "impact") if getattr(args, case)
    }
    if not bags:
        parser.error("give at least one of --case1, --case2, --impact")
    runs = {}
    for case, path in bags.items():
        folder = Path(path)
        if not folder.is_dir():
            parser.error(f"--{case} {path}: no such bag directory")
        if not (folder / "metadata.yaml").exists():
            hint = (
                f" (a run folder? its bag is {folder / 'bag'})"
                if (folder / "bag").is_dir()
                else " (a bag left by a crash? run bag_reindex on it)"
            )
            parser.error(f"--{case} {path}: not a rosbag2 directory, no metadata.yaml{hint}")
        try:
            runs[case] = read_run(folder, contact_time)
        except BagError as error:  # it names the file and the part that cannot be read
            print(f"plot_figures: --{case}: {error}", file=sys.stderr)
            return 2
        except (AnyReaderError, ReaderError, OSError, ValueError) as error:
            parser.error(f"--{case} {path}: cannot read the bag: {error}")
    try:
        written = figures_of_runs(runs, files, args.out, args.title)
    except ParameterError as error:
        parser.error(str(error))
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
