"""``plot_figures``: the paper's Figs. 4–7 from recorded bags, as PNG files.

plot_figures --case1 BAG --case2 BAG --impact BAG --out DIR [--title TEXT] [--contact-time S]

Time counts from the contact: the pre-contact phase (``grasp.contact_time``, by default the
package's common.yaml value) is left out.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rosbags.highlevel import AnyReaderError
from rosbags.rosbag2 import ReaderError

from ..params.resources import config_path
from ..params.schema import load_parameter_files
from ..study.bag_analysis import read_run
from ..study.figures import plot_figures
from ..topics import SIM_NODE


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="plot_figures", description=__doc__.splitlines()[0])
    for case in ("case1", "case2", "impact"):
        parser.add_argument(f"--{case}", help=f"rosbag2 directory of the {case} run")
    parser.add_argument("--out", required=True, help="folder for the PNG files")
    parser.add_argument("--title", default="", help="prefix of the figure titles")
    parser.add_argument(
        "--contact-time",
        type=float,
        default=None,
        help="sim time of the grasp in the bags [s] (default: grasp.contact_time of the "
        "package's common.yaml)",
    )
    args = parser.parse_args(argv)
    contact_time = args.contact_time
    if contact_time is None:
        common = load_parameter_files([config_path("common.yaml")], SIM_NODE)
        contact_time = common.get("grasp.contact_time", 0.0)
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
        except (AnyReaderError, ReaderError, OSError, ValueError) as error:
            parser.error(f"--{case} {path}: cannot read the bag: {error}")
    for written in plot_figures(runs, args.out, args.title):
        print(written)
    return 0


if __name__ == "__main__":
    sys.exit(main())
