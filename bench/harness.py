"""What every bench shares: this tree's code timed beside a baseline's in one run, and the
result file each bench writes.

A worker process (:mod:`worker`) is started for each tree: this working tree, and a ``git
archive`` of the baseline (``--baseline REV``: a commit or a tag) unpacked into a temporary
folder. Each worker imports ``space_robot_impedance`` from its own tree and runs the cases
of :mod:`worker` on request; the driver asks them in turn, a batch at a time, so both see
the same machine load, and reports medians and the ratio. Only public functions that both
trees have are called, so the comparison is of the same work.

Each bench writes ``bench/results/<name>.json`` (:func:`write_result`): its goal, the command,
the commit, the machine and its load, and the rows; ``docs/performance.md`` is rendered from
those files (``python -m space_robot_impedance.tools.docs_pages``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
REPO = BENCH.parent
RESULTS = BENCH / "results"
#: above this 1-minute load average before a bench starts, its numbers are not written
MAX_LOAD = 1.0


def settled_load(wait: float = 120.0) -> float:
    """The 1-minute load average once it has fallen below :data:`MAX_LOAD` (the bench before
    this one still counts in it for a minute), or after ``wait`` seconds."""
    import time

    deadline = time.monotonic() + wait
    while os.getloadavg()[0] > MAX_LOAD and time.monotonic() < deadline:
        time.sleep(5.0)
    return os.getloadavg()[0]


#: the load before this bench's own work, which the bench itself then adds to
START_LOAD = settled_load()


def add_baseline_argument(parser: argparse.ArgumentParser) -> None:
    """``--baseline REV``: the commit or tag to time beside this tree."""
    parser.add_argument(
        "--baseline",
        default="HEAD",
        metavar="REV",
        help="the commit or tag timed beside this working tree (default: %(default)s)",
    )


def commit_of(rev: str) -> str:
    """The short hash of ``rev`` in this repository."""
    return subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--short", rev],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()


def tree_state() -> str:
    """This tree's commit, ``+`` when the working tree differs from it."""
    dirty = subprocess.run(
        ["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    return commit_of("HEAD") + ("+" if dirty else "")


def machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"


def write_result(
    name: str,
    title: str,
    goal: str,
    command: str,
    columns: list[str],
    rows: list[dict],
    notes: str = "",
) -> Path:
    """Write ``bench/results/<name>.json`` for ``docs/performance.md``, with the commit, the
    machine and its 1-minute load before the bench. Above :data:`MAX_LOAD` other work was
    running: the absolute numbers are not trustworthy and the file is not written (the
    ratios printed stay valid)."""
    load = START_LOAD
    print(f"\n1-minute load average before the bench: {load:.2f}")
    if load > MAX_LOAD:
        print(f"{name}: the load was above {MAX_LOAD:g}: bench/results/{name}.json not written")
        return RESULTS / f"{name}.json"
    RESULTS.mkdir(exist_ok=True)
    result = {
        "title": title,
        "goal": goal,
        "command": command,
        "commit": tree_state(),
        "machine": machine(),
        "load": load,
        "columns": columns,
        "rows": rows,
        "notes": notes,
    }
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {path.relative_to(REPO)}")
    return path


def baseline_tree(commit: str, into: Path) -> Path:
    """The package of ``commit`` unpacked under ``into`` (its ``git archive``)."""
    archive = into / "baseline.tar"
    with open(archive, "wb") as out:
        subprocess.run(
            ["git", "-C", str(REPO), "archive", "--format=tar", commit],
            stdout=out,
            check=True,
        )
    tree = into / commit
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    return tree


class Worker:
    """One tree's benchmark process: ``run(case, repeats)`` -> seconds per repeat."""

    def __init__(self, tree: Path, label: str) -> None:
        self.label = label
        self.process = subprocess.Popen(
            [sys.executable, str(BENCH / "worker.py"), str(tree)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def run(self, case: str, repeats: int) -> list[float]:
        self.process.stdin.write(json.dumps({"case": case, "repeats": repeats}) + "\n")
        self.process.stdin.flush()
        reply = json.loads(self.process.stdout.readline())
        if "error" in reply:
            raise RuntimeError(f"{self.label} worker, case {case!r}: {reply['error']}")
        return reply["seconds"]

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait(30)


def compare(
    cases: list[str], repeats: int, baseline: str, batches: int = 10
) -> dict[str, dict[str, np.ndarray]]:
    """{case: {"baseline": seconds, "new": seconds}}, the trees asked alternately."""
    with tempfile.TemporaryDirectory() as folder:
        workers = {
            "baseline": Worker(baseline_tree(baseline, Path(folder)), f"baseline {baseline}"),
            "new": Worker(REPO, "working tree"),
        }
        try:
            samples = {case: {name: [] for name in workers} for case in cases}
            per_batch = max(1, repeats // batches)
            for _ in range(batches):
                for case in cases:
                    for name, worker in workers.items():
                        samples[case][name] += worker.run(case, per_batch)
        finally:
            for worker in workers.values():
                worker.close()
    return {
        case: {name: np.array(values) for name, values in by_tree.items()}
        for case, by_tree in samples.items()
    }


def rows(results: dict[str, dict[str, np.ndarray]], unit: float = 1e6) -> list[dict]:
    """One row per case: median and p99 of both trees (µs by default) and the ratio."""
    out = []
    for case, by_tree in results.items():
        old, new = unit * by_tree["baseline"], unit * by_tree["new"]
        out.append(
            {
                "case": case,
                "baseline median": float(np.median(old)),
                "baseline p99": float(np.percentile(old, 99)),
                "new median": float(np.median(new)),
                "new p99": float(np.percentile(new, 99)),
                "speed-up": float(np.median(old) / np.median(new)),
            }
        )
    return out


ROW_COLUMNS = ["case", "baseline median", "baseline p99", "new median", "new p99", "speed-up"]


def write_comparison(
    name: str,
    title: str,
    goal: str,
    command: str,
    results: dict[str, dict[str, np.ndarray]],
    notes: str = "",
) -> Path:
    """:func:`write_result` of a :func:`compare`: a row per case (:func:`rows`)."""
    return write_result(name, title, goal, command, ROW_COLUMNS, rows(results), notes)


def table(results: dict[str, dict[str, np.ndarray]], unit: float = 1e6) -> str:
    """Markdown: median and p99 of both trees (µs by default) and the ratio of medians."""
    lines = [
        "| case | baseline median | baseline p99 | new median | new p99 | speed-up |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for case, by_tree in results.items():
        old, new = unit * by_tree["baseline"], unit * by_tree["new"]
        lines.append(
            f"| {case} | {np.median(old):.0f} | {np.percentile(old, 99):.0f} | "
            f"{np.median(new):.0f} | {np.percentile(new, 99):.0f} | "
            f"{np.median(old) / np.median(new):.2f}× |"
        )
    return "\n".join(lines)
