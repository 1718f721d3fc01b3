"""The controller's input synchronizers: which joint state, odometry and wrench it answers
together, in lock-step (:class:`ExactStampSync`) or from separate sources
(:class:`LatestSync`)."""

from __future__ import annotations

from typing import Any


class ExactStampSync:
    """The controller's inputs paired by stamp (lock-step): it answers a state once the
    joint state, the base odometry and, with force feedback, the wrist wrench of that one
    simulation stamp have all arrived. Each joint-state message is answered once; a state
    sent again with the stamp last answered (a re-offer after a pause or a reset) is
    answered again, with the same command (:attr:`repeat`).

    Args:
        stale_ns: inputs lagging the newest joint state by more than this are stale.
    """

    KINDS = ("joints", "base", "wrench")

    def __init__(self, stale_ns: int) -> None:
        self.stale_ns = int(stale_ns)
        self.latest: dict[str, tuple[int, Any] | None] = dict.fromkeys(self.KINDS)
        self.answered_ns: int | None = None
        self.fresh = False  # a joint state has come since the last answer

    def put(self, kind: str, stamp: int, message: Any) -> None:
        if kind not in self.KINDS:
            raise ValueError(f"input kind {kind!r}: must be one of {list(self.KINDS)}")
        self.latest[kind] = (int(stamp), message)
        if kind == "joints":
            self.fresh = True

    def message(self, kind: str) -> Any:
        entry = self.latest[kind]
        return None if entry is None else entry[1]

    def ready(self, needs_wrench: bool, now_ns: int = 0) -> tuple[int | None, list[int]]:
        """(stamp of a complete input set to answer or None, the lagging stamps if any input
        is stale); ``now_ns`` is not needed here (the stamps pair the inputs)."""
        wanted = ("joints", "base", "wrench") if needs_wrench else ("joints", "base")
        if not self.fresh or any(self.latest[kind] is None for kind in wanted):
            return None, []
        t_ns = self.latest["joints"][0]
        stamps = [self.latest[kind][0] for kind in wanted[1:]]
        if any(stamp != t_ns for stamp in stamps):
            lagging = [stamp for stamp in stamps if t_ns - stamp > self.stale_ns]
            return None, lagging  # the matching messages of this stamp may still be on their way
        return t_ns, []

    @property
    def repeat(self) -> bool:
        """The complete set is the state answered last, sent again."""
        return self.latest["joints"] is not None and self.latest["joints"][0] == self.answered_ns

    def went_back(self, t_ns: int) -> bool:
        """The state stamp went back in time (the simulator was reset)."""
        return self.answered_ns is not None and t_ns < self.answered_ns

    def answered(self, t_ns: int) -> None:
        self.answered_ns = int(t_ns)
        self.fresh = False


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

    def ready(self, needs_wrench: bool, now_ns: int = 0) -> tuple[int | None, list[int]]:
        """(the newest joint state's stamp if every input is fresh at ``now_ns``, else None;
        the stamps of the stale inputs)."""
        wanted = ("joints", "base", "wrench") if needs_wrench else ("joints", "base")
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

    def went_back(self, t_ns: int) -> bool:
        """The joint state's stamp went back in time (a reset simulator, a new driver)."""
        return self.answered_ns is not None and t_ns < self.answered_ns
