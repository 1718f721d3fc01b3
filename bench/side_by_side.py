"""Time this tree's code beside a baseline commit's, in one run, under the same load.

A worker process is started for each tree: this working tree, and a ``git archive`` of
``--baseline`` (default :data:`BASELINE`, the last commit before the speed work) unpacked into
a temporary folder. Each worker imports ``space_robot_impedance`` from its own tree and runs
the cases of :mod:`bench_cases` on request; the driver asks them in turn, a batch at a time,
so both see the same machine load, and prints medians and the ratio.

Only public functions that both trees have are called (``bench_cases``), so the comparison
is of the same work.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

#: The last commit before the speed work (round 2): "today's code" of the speed issue.
BASELINE = "87aee40"
BENCH = Path(__file__).resolve().parent
REPO = BENCH.parent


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
            [sys.executable, str(BENCH / "bench_worker.py"), str(tree)],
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
    cases: list[str], repeats: int, batches: int = 10, baseline: str = BASELINE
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
