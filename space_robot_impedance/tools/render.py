"""``render``: a recorded bag -> an animation of the capture (GIF, or MP4 with ffmpeg).

    render BAG [--out FILE] [--overwrite] [--fps 10] [--frames 120] [--title TEXT]
        [--contact-time S]

By default it writes ``capture.gif`` beside the bag (in the run's folder, as ``run_scenarios``
does) and never replaces a file without ``--overwrite``, nor with it a file that is no GIF or
MP4.

The chaser's base and the target as boxes of their mass and inertia, the arm through its
joints, in ``world``, with the time from the contact and the end-effector's speed relative
to the base (the controller's task twist) overlaid; from the bag alone (its
``/robot_description``, joint states and base odometry). matplotlib, no GPU.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rosbags.highlevel import AnyReaderError
from rosbags.rosbag2 import ReaderError

from ..params.resources import config_path
from ..params.schema import load_parameter_files
from ..study.pictures.animation import render_capture
from ..study.runs.bag_analysis import BagError, read_description, read_run
from ..topics import SIM_NODE
from .cli import refusal_to_replace, tool_parser


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("render", __doc__)
    parser.add_argument("bag", help="rosbag2 directory (with /robot_description recorded)")
    parser.add_argument(
        "--out", help="output file, .gif or .mp4 (default: capture.gif beside the bag)"
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    parser.add_argument("--fps", type=int, default=10, help="frames per second")
    parser.add_argument("--frames", type=int, default=120, help="frames over the whole run")
    parser.add_argument("--title", default="", help="title (default: the bag's name)")
    parser.add_argument(
        "--contact-time",
        type=float,
        default=None,
        help="sim time of the grasp [s] (default: the package's common.yaml)",
    )
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = str(Path(args.bag).resolve().parent / "capture.gif")
    if args.fps < 1 or args.frames < 2:
        parser.error(f"--fps {args.fps} --frames {args.frames}: need fps >= 1, frames >= 2")
    if Path(args.out).suffix not in (".gif", ".mp4"):
        parser.error(f"--out {args.out}: must end in .gif or .mp4")
    if Path(args.out).exists():
        if not args.overwrite:
            parser.error(
                f"--out {args.out} exists: give --overwrite to replace it, or another --out"
            )
        why = refusal_to_replace(args.out)
        if why:
            parser.error(f"--overwrite will not replace --out {args.out}: {why}")
    folder = Path(args.bag)
    if not (folder / "metadata.yaml").is_file():
        parser.error(f"{args.bag}: not a rosbag2 directory (no metadata.yaml)")
    contact_time = args.contact_time
    if contact_time is None:
        common = load_parameter_files([config_path("common.yaml")], SIM_NODE)
        contact_time = common.get("grasp.contact_time", 0.0)
    try:
        run = read_run(folder, contact_time)
        description = read_description(folder)
        print(render_capture(run, description, args.out, args.fps, args.frames, args.title))
    except BagError as error:  # it names the file and the part that cannot be read
        print(f"render: {error}", file=sys.stderr)
        return 2
    except (AnyReaderError, ReaderError, OSError, ValueError) as error:
        parser.error(f"{args.bag}: {error}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
