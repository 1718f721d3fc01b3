"""Running a sweep: its points on a Dask cluster (a local one by default), rows written
by the client as results arrive, resume and lost workers."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..runs.progress import Progress
from .points import _failed_row, run_point
from .results import ResultsFile
from .spec import Factor, SweepPoint, SweepSpec


@dataclass
class SweepRun:
    """What :func:`run_sweep` did: every finished row (point order), and how many ran now."""

    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    wall_time: float


def run_sweep(
    spec: SweepSpec,
    results: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    serial: bool = False,
    resume: bool = False,
    limit: int | None = None,
    progress: bool = True,
    run: Callable[[SweepPoint, Sequence[Factor]], dict[str, Any]] = run_point,
) -> SweepRun:
    """Run the sweep's points not yet in ``results`` (with ``resume``; without it the file is
    started afresh), each row appended as it finishes.

    ``serial``: in this process, in point order. Otherwise on Dask: the scheduler at
    ``scheduler`` (``tcp://host:8786``; its workers need this package installed), or a
    ``LocalCluster`` of ``workers`` single-threaded processes (default: every core). A
    worker lost mid-point has its point run again elsewhere by the scheduler; each row is
    written once, by this process, when its point's result arrives. ``limit``: run at
    most this many of the remaining points (a partial sweep to resume later).
    """
    started = time.perf_counter()
    points = spec.points()
    file = ResultsFile(results, spec.columns)
    done = file.load(points) if resume else {}
    if not resume:
        file.create()
    todo = [p for p in points if p.index not in done][: limit if limit is not None else None]
    finished = dict(done)
    bar = Progress(len(points), "point", initial=len(done), enabled=progress)
    try:
        for row in _results(todo, spec.factors, scheduler, workers, serial, run):
            row = file.append(row)
            finished[row["point"]] = row
            failed = sum(r["outcome"] not in ("converged", "refused") for r in finished.values())
            bar.update(1, failed=failed)
    finally:
        bar.close()
    rows = [finished[i] for i in sorted(finished)]
    return SweepRun(rows, len(finished) - len(done), len(done), time.perf_counter() - started)


def _results(
    todo: list[SweepPoint],
    factors: Sequence[Factor],
    scheduler: str | None,
    workers: int | None,
    serial: bool,
    run: Callable,
) -> Iterable[dict[str, Any]]:
    if serial or not todo:
        for point in todo:
            try:
                yield run(point, factors)
            except Exception as error:  # noqa: BLE001 - recorded, the sweep goes on
                yield _failed_row(point, factors, error)
        return
    from dask.distributed import Client, LocalCluster, as_completed

    if scheduler:
        client, cluster = Client(scheduler), None
    else:
        cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # any free port: never in another cluster's way
        )
        client = Client(cluster)
    try:
        keys = [f"sweep-point-{p.index}-{p.key}" for p in todo]
        futures = client.map(run, todo, factors=list(factors), key=keys, pure=False)
        by_key = {f.key: p for f, p in zip(futures, todo, strict=True)}
        for future in as_completed(futures):
            try:
                yield future.result()
            except Exception as error:  # noqa: BLE001 - e.g. its workers kept dying
                yield _failed_row(by_key[future.key], factors, error)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
