"""Progress of long work (a run's simulation time, a sweep's points) that suits where it is
shown: a tqdm bar on a terminal; on a pipe or a log file (CI, ``make run > log``), where a
bar's carriage returns would make one endless line, a plain line at every tenth."""

from __future__ import annotations

import sys
from typing import TextIO

from tqdm import tqdm

#: a plain line every this fraction of the total when the stream is not a terminal
LINE_EVERY = 0.1


class Progress:
    """``update_to(value, **postfix)``: ``value`` of ``total`` (``unit``) done so far."""

    def __init__(
        self,
        total: float,
        unit: str,
        desc: str = "",
        initial: float = 0,
        enabled: bool = True,
        stream: TextIO | None = None,
        position: int = 0,
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.total, self.unit, self.desc, self.enabled = total, unit, desc, enabled
        self.tty = enabled and self.stream.isatty()
        self.bar = tqdm(
            total=total,
            initial=initial,
            unit=unit,
            desc=desc,
            file=self.stream,
            disable=not self.tty,
            smoothing=0.1,
            dynamic_ncols=True,
            position=position,  # the terminal line of this bar, when several run at once
        )
        self.value = initial
        self.next_line = LINE_EVERY * total

    def update_to(self, value: float, **postfix) -> None:
        self.value = value
        if self.tty:
            self.bar.set_postfix(postfix, refresh=False)
            self.bar.update(value - self.bar.n)
        elif self.enabled and value >= self.next_line - 1e-9 * self.total:
            while self.next_line <= value + 1e-9 * self.total:
                self.next_line += LINE_EVERY * self.total
            extra = "".join(f", {name} {shown}" for name, shown in postfix.items())
            prefix = f"{self.desc}: " if self.desc else ""
            self.stream.write(f"{prefix}{value:g} / {self.total:g} {self.unit}{extra}\n")
            self.stream.flush()

    def update(self, n: float = 1, **postfix) -> None:
        self.update_to(self.value + n, **postfix)

    def close(self) -> None:
        self.bar.close()
