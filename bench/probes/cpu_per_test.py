"""Where the test suite's time goes: CPU seconds per test and per module.

    PYTHONPATH=bench/probes python -m pytest -q test -n 3 --dist worksteal -p cpu_per_test
    python bench/probes/cpu_per_test.py            (the table of the last run)

As a pytest plugin (``-p cpu_per_test``, every xdist worker loads it) it records, around each
test, ``os.times()`` of the test process itself and of the child processes it waited for (the
nodes it started, the pools of the in-process runs once closed) and the wall time, one line per
test in a file per process under ``$CPU_PER_TEST_DIR`` (default: the temp folder's
``cpu_per_test``; records are appended, so remove it before a run). As a script it sums them
by module.
"""

from __future__ import annotations

import collections
import os
import sys
import tempfile
import time
from pathlib import Path

import pytest

FOLDER = Path(os.environ.get("CPU_PER_TEST_DIR", Path(tempfile.gettempdir()) / "cpu_per_test"))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    before, started = os.times(), time.monotonic()
    yield
    after = os.times()
    own = after.user - before.user + after.system - before.system
    children = (
        after.children_user - before.children_user + after.children_system - before.children_system
    )
    FOLDER.mkdir(parents=True, exist_ok=True)
    with open(FOLDER / f"{os.getpid()}.tsv", "a") as out:
        out.write(f"{item.nodeid}\t{own:.2f}\t{children:.2f}\t{time.monotonic() - started:.2f}\n")


def main() -> int:
    by_module: dict[str, list[float]] = collections.defaultdict(lambda: [0.0, 0.0, 0.0, 0])
    for path in FOLDER.glob("*.tsv"):
        for line in path.read_text().splitlines():
            test, own, children, wall = line.split("\t")
            row = by_module[test.split("::")[0]]
            row[0] += float(own)
            row[1] += float(children)
            row[2] += float(wall)
            row[3] += 1
    if not by_module:
        print(f"no records in {FOLDER}: run the suite with -p cpu_per_test first", file=sys.stderr)
        return 1
    print("| module | tests | own CPU [s] | children's CPU [s] | workers' wall [s] |")
    print("|---|---:|---:|---:|---:|")
    for module, (own, children, wall, count) in sorted(
        by_module.items(), key=lambda item: -(item[1][0] + item[1][1])
    ):
        print(f"| {module} | {count} | {own:.1f} | {children:.1f} | {wall:.1f} |")
    totals = [sum(row[i] for row in by_module.values()) for i in range(3)]
    print(f"| total | | {totals[0]:.1f} | {totals[1]:.1f} | {totals[2]:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
