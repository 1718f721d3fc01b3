"""``plot_figures``: the paper's Figs. 4–7 from recorded bags, as PNG files.

plot_figures --case1 BAG --case2 BAG --impact BAG --out DIR [--title TEXT]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rosbags.highlevel import AnyReaderError
from rosbags.rosbag2 import ReaderError

from ..study.bag_analysis import read_run
from ..study.figures import plot_figures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="plot_figures", description=__doc__.splitlines()[0])
    for case in ("case1", "case2", "impact"):
        parser.add_argument(f"--{case}", help=f"rosbag2 directory of the {case} run")
    parser.add_argument("--out", required=True, help="folder for the PNG files")
    parser.add_argument("--title", default="", help="prefix of the figure titles")
    args = parser.parse_args(argv)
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
            runs[case] = read_run(folder)
        except (AnyReaderError, ReaderError, OSError, ValueError) as error:
            parser.error(f"--{case} {path}: cannot read the bag: {error}")
    for written in plot_figures(runs, args.out, args.title):
        print(written)
    return 0


if __name__ == "__main__":
    sys.exit(main())
