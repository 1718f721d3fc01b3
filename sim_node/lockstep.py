"""The simulator's command protocol as a plain class (ROS-free): which command answers
which state, what a bad command becomes, when a missing one times out, and the counters.

The node calls it once per message or timer tick and does what it says; the rules are
documented in docs/design.md, "Commands".
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

COUNTERS = ("timeouts", "rejected_commands", "saturated_commands", "stale_commands")


class CommandPairing:
    """Pairs commands with states and validates them.

    Args:
        effort_limit: (n,) URDF effort limits; torques beyond them are saturated.
        command_timeout: lock-step wait for an answer before a zero-torque period [s].
        clock: monotonic wall clock [s] (injectable for tests).
    """

    def __init__(
        self,
        effort_limit: np.ndarray,
        command_timeout: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.effort_limit = np.asarray(effort_limit, dtype=float)
        self.command_timeout = float(command_timeout)
        self.clock = clock
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.reset()

    @property
    def n_joints(self) -> int:
        return len(self.effort_limit)

    def reset(self) -> None:
        """Back to the start of a run: no command seen, zero torque held."""
        self.latest_tau = np.zeros(self.n_joints)
        self.first_command_seen = False
        self.offered, self.offered_to = False, 0
        self.state_published()

    def _count(self, name: str) -> int:
        self.counters[name] += 1
        return self.counters[name]

    def validated(self, tau: np.ndarray) -> tuple[np.ndarray, str | None]:
        """(torque to apply, warning or None) for a received command: a wrong length or a
        non-finite value holds the last valid torque; beyond the limits saturates."""
        n = self.n_joints
        if tau.shape != (n,) or not np.all(np.isfinite(tau)):
            count = self._count("rejected_commands")
            why = f"{tau.size} values for {n} joints" if tau.shape != (n,) else "NaN or inf"
            return (
                self.latest_tau,
                f"command rejected ({why}; {count} so far): holding the last valid torque",
            )
        warning = None
        if np.any(np.abs(tau) > self.effort_limit):
            count = self._count("saturated_commands")
            warning = f"command beyond the URDF effort limits saturated ({count} so far)"
            tau = np.clip(tau, -self.effort_limit, self.effort_limit)
        self.latest_tau = tau
        return tau, warning

    def on_command(
        self, tau: np.ndarray, answers_ns: int | None, waiting_ns: int
    ) -> tuple[np.ndarray | None, str | None]:
        """(torque that answers the state of stamp ``waiting_ns`` or None, warning or None).

        A command tagged with another stamp is stale (dropped, counted); an untagged one
        answers the state being waited on.
        """
        if answers_ns is not None and answers_ns != waiting_ns:
            self._count("stale_commands")
            return None, None
        tau, warning = self.validated(np.asarray(tau, dtype=float))
        self.first_command_seen = True
        return tau, warning

    def state_published(self) -> None:
        """A state was published: its answer is due within ``command_timeout``."""
        self.deadline = self.clock() + self.command_timeout

    def timed_out(self) -> bool:
        """True (and counted) when the answer to the published state is overdue. Never
        before the first command: until then the sim waits for a controller to appear."""
        if not self.first_command_seen or self.clock() < self.deadline:
            return False
        self._count("timeouts")
        self.state_published()
        return True

    def should_offer_first_state(self, readers: int, everyone_ready: bool) -> bool:
        """Before the first command: offer state 0 once everyone awaited is matched, and
        again only when more readers have matched since (reliable delivery covers the
        others)."""
        if self.first_command_seen:
            return False
        if (self.offered and readers > self.offered_to) or (not self.offered and everyone_ready):
            self.offered, self.offered_to = True, readers
            return True
        return False

    def offered_now(self, readers: int) -> None:
        """State 0 was published outside :meth:`should_offer_first_state` (a reset)."""
        self.offered, self.offered_to = True, readers
