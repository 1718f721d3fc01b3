"""The main job (``make run``): six 60 s runs over DDS with bags, figures and captures.

    python bench/bench_main_job.py [--duration 60] [--scenarios ...] [--keep DIR]

Runs this tree's ``run_scenarios`` as a whole process into a temporary folder and reports
its wall time, the CPU of everything it started, its exit status and each run's real-time
factor (from its ``summary.json``); ``--keep DIR`` keeps the study there (bags, figures,
``results.md``). One run takes minutes: it is not timed beside a baseline.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness import write_result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--scenarios", nargs="*", default=None, metavar="FAMILY/CASE")
    parser.add_argument("--keep", metavar="DIR", help="keep the study in DIR (must not exist)")
    args = parser.parse_args()
    runner = shutil.which("run_scenarios") or str(Path(sys.executable).with_name("run_scenarios"))
    folder = Path(tempfile.mkdtemp(prefix="bench_main_job_"))
    command = [runner, "--out", str(folder / "study"), "--duration", f"{args.duration:g}"]
    if args.scenarios:
        command += ["--scenarios", *args.scenarios]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.monotonic()
    status = subprocess.run(command, stdout=subprocess.DEVNULL).returncode
    wall = time.monotonic() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    summary = json.loads((folder / "study" / "summary.json").read_text()) if status == 0 else []
    if args.keep:
        shutil.move(str(folder / "study"), args.keep)
    shutil.rmtree(folder)
    rtfs = " / ".join(f"{run['real_time_factor']:.2f}" for run in summary)
    row = {
        "runs": len(summary),
        "duration [s]": args.duration,
        "wall [s]": wall,
        "CPU [s]": cpu,
        "cores busy": cpu / wall,
        "exit status": status,
        "real-time factor per run": rtfs,
    }
    print("| " + " | ".join(row) + " |")
    print("|" + "---|" * len(row))
    print("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in row.values()))
    scenarios = " ".join(args.scenarios or [])
    write_result(
        "main_job",
        "The main job",
        "`make run`: the paper's six scenarios, 60 s each over DDS in lock-step, two at a "
        "time, with bags, figures and captures; the wall time of the whole job.",
        f"python bench/bench_main_job.py --duration {args.duration:g}"
        + (f" --scenarios {scenarios}" if scenarios else ""),
        list(row),
        [row],
    )
    return status


if __name__ == "__main__":
    sys.exit(main())
