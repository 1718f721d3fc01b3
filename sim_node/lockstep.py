"""The simulator's command protocol as a plain class (ROS-free): which command answers
which state, what a bad command becomes, what happens when an answer is late, and the
counters. The node calls it once per message or timer tick and does what it says; the
rules are in docs/design.md, "Commands".
"""

from __future__ import annotations

import time
from collections.abc import Callable
from enum import Enum

import numpy as np

from space_robot_impedance.topics import SIM_COUNTERS as COUNTERS

REOFFER_TIMEOUTS = 10
READER_SETTLE = 0.3  # s
#: a state whose answer is late is offered again at most this many times (after
#: command_timeout, 2x, 4x, ... that): then the run is stalled (ERROR), and still waits
MAX_REOFFERS = 6


class Overdue(Enum):
    """What a lock-step sim does when the answer to its state is not there yet."""

    WAIT = 0  # keep waiting, nothing to say
    WARN = 1  # say so and offer the state again (``late_answers``)
    STALLED = 2  # the re-offers are spent: say so once (ERROR), and keep waiting
    ZERO_TORQUE = 3  # no controller is matched: one period with zero torque (``timeouts``)


class CommandPairing:
    """Pairs commands with states and validates them.

    Args:
        effort_limit: (n,) URDF effort limits; torques beyond them are saturated.
        command_timeout: lock-step: wait before the first warning about a late answer, and
            before a zero-torque period when no controller is matched [s, wall clock].
        max_command_age_ns: free-running: the oldest command still applied [ns, sim time].
        clock: monotonic wall clock [s] (injectable for tests).
    """

    def __init__(
        self,
        effort_limit: np.ndarray,
        command_timeout: float,
        max_command_age_ns: int = 0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.effort_limit = np.asarray(effort_limit, dtype=float)
        self.command_timeout = float(command_timeout)
        self.max_command_age_ns = int(max_command_age_ns)
        self.clock = clock
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.ever_stepped = False  # a reset does not clear it: it is about this process
        self.reset()

    @property
    def n_joints(self) -> int:
        return len(self.effort_limit)

    def reset(self) -> None:
        """Back to the start of a run: no command seen, zero torque held."""
        self.latest_tau = np.zeros(self.n_joints)
        self.latest_ns: int | None = None  # the stamp the held command answers (free-running)
        self.answered_ns: int | None = None  # the last state answered (lock-step)
        self.offered_again_ns: int | None = None  # the last state published more than once
        self.pending: np.ndarray | None = None  # an answer that came while paused
        self.first_command_seen = False
        self.offered, self.offered_to = False, 0
        self.ready_since: float | None = None
        self.state_published()

    def _count(self, name: str) -> int:
        self.counters[name] += 1
        return self.counters[name]

    def validated(self, tau: np.ndarray) -> tuple[np.ndarray, str | None]:
        """(torque to apply, warning or None) for a received command: a wrong length or a
        non-finite value holds the last valid torque; beyond the limits saturates."""
        problem = self.rejection(tau)
        if problem:
            count = self._count("rejected_commands")
            return self.latest_tau, (
                f"command rejected ({problem}; {count} so far): holding the last valid torque"
            )
        warning = None
        if (np.abs(tau) > self.effort_limit).any():
            count = self._count("saturated_commands")
            warning = f"command beyond the URDF effort limits saturated ({count} so far)"
            tau = np.clip(tau, -self.effort_limit, self.effort_limit)
        self.latest_tau = tau
        return tau, warning

    def rejection(self, tau: np.ndarray) -> str | None:
        n = self.n_joints
        if tau.shape != (n,):
            return f"{tau.size} values for {n} joints"
        return None if np.isfinite(tau).all() else "NaN or inf"

    # --- lock-step ----------------------------------------------------------------

    def on_command(
        self, tau: np.ndarray, answers_ns: int | None, waiting_ns: int
    ) -> tuple[np.ndarray | None, str | None]:
        """Lock-step: (torque that answers the state of stamp ``waiting_ns`` or None,
        warning or None).

        Only a command tagged with ``waiting_ns`` answers it. An untagged command or one
        whose tag is malformed is nobody's answer (``foreign_commands``: another publisher
        on the topic, a ros2_control controller); one tagged with another stamp is stale
        (dropped, counted; a second answer to the state just answered also counts as
        ``duplicate_answers``). None of them takes a step.
        """
        if answers_ns is None:
            count = self._count("foreign_commands")
            return None, (
                f"a command without an answers_ns tag ignored ({count} so far): lock-step "
                "takes only answers to the awaited state"
            )
        if answers_ns != waiting_ns:
            self._count("stale_commands")
            # a state offered again is answered again: that second answer is expected
            if answers_ns == self.answered_ns and answers_ns != self.offered_again_ns:
                count = self._count("duplicate_answers")
                return None, (
                    f"a second answer to t = {answers_ns * 1e-9:.3f} s ({count} so far): "
                    "is more than one controller publishing commands?"
                )
            return None, None
        tau, warning = self.validated(np.asarray(tau, dtype=float))
        self.first_command_seen = True
        return tau, warning

    def answers_another_plant(self, answers_ns: int | None, waiting_ns: int) -> bool:
        """Before this simulator's first step (a reset does not count: in-flight answers to
        the states before it may still come), a command tagged with a stamp other than the
        awaited one answers states this simulator never published: a controller on the graph
        follows another plant (a simulator, a bag played with its commands). This is evidence
        even when discovery has not yet shown the other plant's publishers."""
        return not self.ever_stepped and answers_ns is not None and answers_ns != waiting_ns

    def offered_again(self, ns: int) -> None:
        """The state of ``ns`` was published again (late answer, late reader, resume)."""
        self.offered_again_ns = ns

    def stepped(self, answered_ns: int) -> None:
        """The state of stamp ``answered_ns`` was answered and the plant stepped."""
        self.answered_ns = answered_ns
        self.ever_stepped = True

    def state_published(self, readers: int = 0) -> None:
        """A state was published to ``readers`` matched readers: its answer is due within
        ``command_timeout``."""
        self.published_at = self.clock()
        self.published_to, self.joined_at = readers, None
        self.warnings_sent = 0
        self.stalled = False
        # the last overdue() check of this wait: from the publication on, so that a stop of
        # this process right after it is not counted as the controller's lateness
        self._last_check = self.published_at

    def waited(self) -> float:
        """Wall seconds the published state has waited for its answer (0 before the first
        command: nothing is due then)."""
        return self.clock() - self.published_at if self.first_command_seen else 0.0

    def should_publish_again(self, readers: int) -> bool:
        """A reader matched after the state awaiting an answer was published (a controller
        restarted): it never saw that state, so publish it again, once per new reader, after
        ``READER_SETTLE`` s (discovery must finish on the reader's side too, or a volatile
        sample sent at once may never reach it)."""
        if readers <= self.published_to:
            self.published_to, self.joined_at = readers, None
            return False
        if self.joined_at is None:
            self.joined_at = self.clock()
        if self.clock() - self.joined_at < READER_SETTLE:
            return False
        self.published_to, self.joined_at = readers, None
        return True

    def overdue(self, controller_matched: Callable[[], bool]) -> Overdue:
        """What to do while the answer to the published state has not come.

        While a controller is matched the sim waits however long it takes, so a run is the
        same whatever the load: after ``command_timeout``, then after 2x, 4x, ... that, a
        warning and the state offered again (``late_answers``; the controller's inputs may
        have lost it to a stray message), at most ``MAX_REOFFERS`` times, then STALLED once.
        When none is matched (it died) and a first command was seen, one period with zero
        torque (``timeouts``). Before the first command the sim
        waits for a controller to appear. ``controller_matched`` (a graph query) is asked
        only once an answer is ``command_timeout`` late: asked on every tick of a run, such
        queries slowed lock-step. The time in which this process itself did not run (a gap of
        more than half ``command_timeout`` between two checks: SIGSTOP) is nobody's lateness.
        """
        now = self.clock()
        last, self._last_check = self._last_check, now
        if last is not None and now - last > self.command_timeout / 2:
            # this process did not run meanwhile (SIGSTOP, a suspended machine): no one was
            # late in that time, and the answer may be queued behind this tick
            self.published_at += now - last
        waited = now - self.published_at
        if not self.first_command_seen or waited < self.command_timeout:
            return Overdue.WAIT
        if not controller_matched():
            self._count("timeouts")
            self.state_published()
            return Overdue.ZERO_TORQUE
        if waited < self.command_timeout * 2**self.warnings_sent:
            return Overdue.WAIT
        if self.warnings_sent < MAX_REOFFERS:
            self.warnings_sent += 1
            self._count("late_answers")
            return Overdue.WARN
        if not self.stalled:
            self.stalled = True
            return Overdue.STALLED
        return Overdue.WAIT

    def should_offer_first_state(self, readers: int, everyone_ready: bool) -> bool:
        """Before the first command: offer state 0 once everyone awaited has been matched for
        ``READER_SETTLE`` s (the other readers of the same participants match a moment
        later), and again every ``REOFFER_TIMEOUTS`` x ``command_timeout`` while no answer
        comes (a reader that missed it); not on every reader that matches later, which would
        put state 0 twice into a recording that had it already."""
        if self.first_command_seen or not everyone_ready:
            self.ready_since = None
            return False
        if self.ready_since is None:
            self.ready_since = self.clock()
        if not self.offered and self.clock() - self.ready_since < READER_SETTLE:
            return False
        if (
            not self.offered
            or self.clock() - self.published_at >= REOFFER_TIMEOUTS * self.command_timeout
        ):
            self.offered, self.offered_to = True, readers
            return True
        return False

    def offered_now(self, readers: int) -> None:
        """State 0 was published outside :meth:`should_offer_first_state` (a reset)."""
        self.offered, self.offered_to = True, readers

    # --- free-running -------------------------------------------------------------

    def on_free_running_command(
        self, tau: np.ndarray, answers_ns: int | None, sim_ns: int
    ) -> str | None:
        """Free-running: hold the newest valid command; a tagged command older than the
        one held, or older than ``max_command_age`` now, is stale. Returns a warning."""
        if answers_ns is not None and (
            answers_ns > sim_ns
            or sim_ns - answers_ns > self.max_command_age_ns
            or (self.latest_ns is not None and answers_ns < self.latest_ns)
        ):
            self._count("stale_commands")
            return None
        tau = np.asarray(tau, dtype=float)
        rejected = self.rejection(tau) is not None
        _, warning = self.validated(tau)
        if not rejected:  # a rejected command does not make the held one fresher
            self.latest_ns = sim_ns if answers_ns is None else answers_ns
            self.first_command_seen = True
        return warning

    def free_running_torque(self, sim_ns: int) -> np.ndarray:
        """The torque for the step starting at ``sim_ns``: the held command while it is at
        most ``max_command_age`` old (zero-order hold), else zero (``unanswered_steps``)."""
        if self.latest_ns is not None and sim_ns - self.latest_ns <= self.max_command_age_ns:
            return self.latest_tau
        self._count("unanswered_steps")
        return np.zeros(self.n_joints)
