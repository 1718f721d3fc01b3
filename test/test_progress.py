"""Progress display: a bar on a terminal, plain lines in a log."""

from __future__ import annotations

import io

import numpy as np

from space_robot_impedance.study.runs.progress import Progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_a_bar_on_a_terminal_and_lines_in_a_log():
    log = io.StringIO()
    progress = Progress(60.0, "s", desc="recommended/case1", stream=log)
    for t in np.arange(0.0, 60.05, 0.1):
        progress.update_to(round(t, 1), rtf="0.30")
    progress.close()
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and len(lines) == 10, lines
    assert lines[0] == "recommended/case1: 6 / 60 s, rtf 0.30"
    assert lines[-1].startswith("recommended/case1: 60 / 60 s")
    terminal = _Terminal()
    bar = Progress(10, "point", stream=terminal)
    bar.update(3, failed=1)
    bar.close()
    assert "\r" in terminal.getvalue() and "3/10" in terminal.getvalue()
    quiet = io.StringIO()
    Progress(10, "point", enabled=False, stream=quiet).update(10)
    assert quiet.getvalue() == ""
