"""The controller's input synchronizers: which joint state, odometry and wrench it answers
together, in lock-step (:class:`ExactStampSync`) or from separate sources
(:class:`LatestSync`)."""

from __future__ import annotations

from typing import Any

import numpy as np

KINDS = ("joints", "base", "wrench")


def _same(a: Any, b: Any) -> bool:
    """Two samples with the same numbers (tuples of arrays, arrays, or None)."""
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if a is None or b is None:
        return a is b
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    return a == b


class ExactStampSync:
    """The controller's inputs paired by stamp (lock-step): it answers a state once the
    joint state, the base odometry and, with force feedback, the wrist wrench of that one
    simulation stamp have all arrived.

    The samples of up to ``DEPTH`` stamps are kept, each under its own stamp, so that a
    message of another stamp (a copy of an old state, a stray publisher's) never displaces
    the one the simulator waits on (when full, an old stamp goes first, else the furthest
    ahead). A sample stamped more than ``max_jump_ns`` after the last
    state answered is no state of this run and is refused (:meth:`put` says why), as is a
    second, different sample of one stamp (two plants on one graph: the stamp's samples are
    all dropped, and it is answered only if it is sent again without a conflict). Each
    state is answered
    once; the state answered last is answered again (:attr:`repeat`, the same command) only
    when all its inputs were sent again (the simulator re-offers a whole state whose answer
    is late), not when one topic repeats it.

    Args:
        stale_ns: inputs lagging the newest joint state by more than this are stale.
        max_jump_ns: the furthest ahead of the last answered state a sample may be [ns].
    """

    KINDS = KINDS
    DEPTH = 16

    def __init__(self, stale_ns: int, max_jump_ns: int = 10**10) -> None:
        self.stale_ns, self.max_jump_ns = int(stale_ns), int(max_jump_ns)
        self.clear()

    def clear(self) -> None:
        """Forget every sample and the last state answered: only what comes next counts (a
        controller that starts commanding answers no input it took before)."""
        #: the newest sample of each kind by arrival (diagnostics; 'latest' uses only these)
        self.latest: dict[str, tuple[int, Any] | None] = dict.fromkeys(self.KINDS)
        self.entries: dict[int, dict[str, Any]] = {}
        self.answered_ns: int | None = None
        self.selected_ns: int | None = None
        self._resent: set[str] = set()  # kinds of the answered state received again since

    def _check_kind(self, kind: str) -> None:
        if kind not in self.KINDS:
            raise ValueError(f"input kind {kind!r}: must be one of {list(self.KINDS)}")

    def put(self, kind: str, stamp: int, message: Any) -> str | None:
        """Keep a sample; None, or why it was refused (nothing kept is changed then)."""
        self._check_kind(kind)
        stamp = int(stamp)
        if self.answered_ns is not None and stamp - self.answered_ns > self.max_jump_ns:
            return (
                f"stamped {(stamp - self.answered_ns) * 1e-9:.6g} s after the last state "
                f"answered (t = {self.answered_ns * 1e-9:.3f} s): beyond max_stamp_jump"
            )
        entry = self.entries.get(stamp)
        if entry is None:
            if len(self.entries) >= self.DEPTH:
                del self.entries[self._least_likely()]
            entry = self.entries[stamp] = {}
        elif kind in entry and not _same(entry[kind], message):
            del self.entries[stamp]  # which one is this plant's? Neither is answered
            return (
                f"a different {kind} sample for t = {stamp * 1e-9:.3f} s than the one kept "
                "(both dropped): two sources of states"
            )
        entry[kind] = message
        self.latest[kind] = (stamp, message)
        if stamp == self.answered_ns:
            self._resent.add(kind)
        return None

    def _least_likely(self) -> int:
        """The kept stamp least likely to be the next state: an old one (a copy), else the
        furthest ahead (the next state follows the answered one); never the answered one."""
        others = [s for s in self.entries if s != self.answered_ns]
        older = [s for s in others if self.answered_ns is not None and s < self.answered_ns]
        return min(older) if older else max(others)

    def message(self, kind: str) -> Any:
        """The sample of ``kind`` of the state :meth:`ready` returned last."""
        entry = self.entries.get(self.selected_ns) if self.selected_ns is not None else None
        return None if entry is None else entry.get(kind)

    def ready(self, needs_wrench: bool, now_ns: int = 0) -> tuple[int | None, list[int]]:
        """(stamp of a complete input set to answer or None, the lagging stamps if any input
        is stale); ``now_ns`` is not needed here (the stamps pair the inputs). The newest
        complete unanswered state is answered; one older than the last answered is a reset."""
        wanted = self.KINDS if needs_wrench else self.KINDS[:2]
        complete = [
            s
            for s, entry in self.entries.items()
            if s != self.answered_ns and all(kind in entry for kind in wanted)
        ]
        if complete:
            self.selected_ns = max(complete)
            return self.selected_ns, []
        if self.answered_ns is not None and self._resent.issuperset(wanted):
            self.selected_ns = self.answered_ns
            return self.answered_ns, []
        newest = self.latest["joints"]
        if newest is None or newest[0] == self.answered_ns:
            return None, []
        entry = self.entries.get(newest[0], {})
        lagging = [
            self.latest[kind][0]
            for kind in wanted
            if kind not in entry
            and self.latest[kind] is not None
            and newest[0] - self.latest[kind][0] > self.stale_ns
        ]
        return None, lagging  # the matching messages of this stamp may still be on their way

    @property
    def repeat(self) -> bool:
        """The state to answer is the one answered last, sent again whole."""
        return self.selected_ns is not None and self.selected_ns == self.answered_ns

    def went_back(self, t_ns: int) -> bool:
        """The state stamp went back in time (the simulator was reset)."""
        return self.answered_ns is not None and t_ns < self.answered_ns

    def answered(self, t_ns: int) -> None:
        """The state of ``t_ns`` was answered: the older ones will never be."""
        self.answered_ns = int(t_ns)
        self._resent = set()
        for stamp in [s for s in self.entries if s < self.answered_ns]:
            del self.entries[stamp]

    def refused(self, t_ns: int) -> None:
        """The state of ``t_ns`` was not answered (the law refused it): its inputs go, and
        it is tried again only if it is sent again."""
        self.entries.pop(int(t_ns), None)

    def resync(self) -> None:
        """Forget the last answered state: the next complete one is answered, however far
        ahead (a free-running plant that ran on while this node did not); the states kept
        are the old ones, never answered again."""
        self.answered_ns = None
        self.entries = {}
        self._resent = set()


class LatestSync(ExactStampSync):
    """``sync: latest``: the controller's inputs from separate sources at their own rates
    (ros2_control, Gazebo, a robot driver). Each control period the newest sample of each is
    used if it is at most its ``max_age_ns`` old on the node's clock; the state answered is
    the newest joint state's stamp. A joint state is used for as many periods as it stays
    fresh (a driver slower than the controller); a stale input means no command.

    Args:
        max_age_ns: {kind: the oldest sample still used [ns]} for joints, base, wrench.
    """

    def __init__(self, max_age_ns: dict[str, int]) -> None:
        super().__init__(stale_ns=0)
        missing = set(self.KINDS) - set(max_age_ns)
        if missing:
            raise ValueError(f"max_age for {sorted(missing)} missing")
        self.max_age_ns = {kind: int(age) for kind, age in max_age_ns.items()}

    def put(self, kind: str, stamp: int, message: Any) -> str | None:
        self._check_kind(kind)
        self.latest[kind] = (int(stamp), message)
        return None

    def message(self, kind: str) -> Any:
        entry = self.latest[kind]
        return None if entry is None else entry[1]

    def ready(self, needs_wrench: bool, now_ns: int = 0) -> tuple[int | None, list[int]]:
        """(the newest joint state's stamp if every input is fresh at ``now_ns``, else None;
        the stamps of the stale inputs)."""
        wanted = self.KINDS if needs_wrench else self.KINDS[:2]
        if any(self.latest[kind] is None for kind in wanted):
            return None, []
        stale = [
            self.latest[kind][0]
            for kind in wanted
            if now_ns - self.latest[kind][0] > self.max_age_ns[kind]
        ]
        if stale:
            return None, stale
        return self.latest["joints"][0], []

    @property
    def repeat(self) -> bool:
        """Never: each period computes its own command, the same joint state or not."""
        return False

    def answered(self, t_ns: int) -> None:
        self.answered_ns = int(t_ns)
