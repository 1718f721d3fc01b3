"""The results file (``results.csv``: one row a point, written as points finish, read
back for ``--resume``) and the summary table."""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .spec import OUTCOMES, SweepError, SweepPoint, SweepSpec


class ResultsFile:
    """One CSV row per finished point, appended and flushed as it finishes, so that an
    interrupted sweep loses at most the points that were running."""

    def __init__(self, path: str | Path, columns: Sequence[str]) -> None:
        self.path, self.columns = Path(path), list(columns)

    def load(self, points: Sequence[SweepPoint]) -> dict[int, dict[str, Any]]:
        """The finished rows of these points (by index). A row cut short by an interruption
        is dropped (its point runs again) and the file rewritten without it; a row of
        another sweep is refused."""
        if not self.path.exists():
            return {}
        keys = {p.index: p.key for p in points}
        done: dict[int, dict[str, Any]] = {}
        with self.path.open(newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header != self.columns:
                raise SweepError(
                    f"{self.path}: its columns are not this sweep's; use another --out or "
                    "--overwrite"
                )
            for cells in reader:
                if len(cells) != len(self.columns) or not cells[-1]:
                    continue  # cut short
                row = {
                    name: _parse(value) for name, value in zip(self.columns, cells, strict=True)
                }
                index = row["point"]
                if keys.get(index) != row["key"]:
                    raise SweepError(
                        f"{self.path}: point {index} was run with other parameters than this "
                        "sweep file gives it; use another --out or --overwrite"
                    )
                done[index] = row
        self._write(done.values())
        return done

    def create(self) -> None:
        self._write(())

    def append(self, row: dict[str, Any]) -> dict[str, Any]:
        """Write ``row``; returns it as it reads back (every column, parsed)."""
        unknown = sorted(set(row) - set(self.columns))
        if unknown:
            raise ValueError(f"results row: unknown column '{unknown[0]}'")
        cells = [_text(row.get(name)) for name in self.columns]
        with self.path.open("a", newline="") as handle:
            csv.writer(handle).writerow(cells)
            handle.flush()
            os.fsync(handle.fileno())
        return {name: _parse(text) for name, text in zip(self.columns, cells, strict=True)}

    def _write(self, rows: Iterable[dict[str, Any]]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        partial = self.path.with_suffix(".partial")
        with partial.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.columns)
            for row in rows:
                writer.writerow([_text(row.get(name)) for name in self.columns])
        partial.replace(self.path)


def _text(value: Any) -> str:
    """A cell: floats exactly (repr round-trips), None empty."""
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def _parse(text: str) -> Any:
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """A results file's rows, numbers and booleans parsed, in point order."""
    with Path(path).open(newline="") as handle:
        rows = [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(handle)]
    return sorted((r for r in rows if r.get("wall_time") is not None), key=lambda r: r["point"])


# --- running a sweep -------------------------------------------------------------------


def summary_table(rows: Sequence[dict[str, Any]], spec: SweepSpec) -> str:
    """Markdown: outcome counts overall and per value of each scenario (categorical)
    factor, and the wall time."""
    lines = [f"# Sweep {spec.name}: {len(rows)} points", ""]
    groups: list[tuple[str, list[dict]]] = [("all", list(rows))]
    for factor in spec.factors:
        if factor.numeric or len(factor.columns) > 1:
            continue
        for value in sorted({str(r[factor.name]) for r in rows}):
            chosen = [r for r in rows if str(r[factor.name]) == value]
            groups.append((f"{factor.name} = {value}", chosen))
    lines.append("| points | " + " | ".join(OUTCOMES) + " | median wall time [s] |")
    lines.append("|---|" + "---:|" * (len(OUTCOMES) + 1))
    for name, group in groups:
        counts = [sum(r["outcome"] == o for r in group) for o in OUTCOMES]
        times = [r["wall_time"] for r in group if isinstance(r["wall_time"], float)]
        median = f"{np.median(times):.1f}" if times else "–"
        lines.append(
            f"| {name} ({len(group)}) | " + " | ".join(map(str, counts)) + f" | {median} |"
        )
    return "\n".join(lines)
