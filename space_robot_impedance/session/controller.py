"""The controller's rules per answered state, without ROS.

One :class:`ControllerSession` holds what the controller node and the in-process loop
(:func:`space_robot_impedance.study.loop.closed_loop.run_closed_loop`) both need between two
states: where the plan's t = 0 is on the inputs' clock, the pre-contact tare and the tare
on request, the restart when a stamp goes back, the torque the wrist reading was taken
under, and the telemetry schedule. The node feeds it messages; the loop feeds it the
simulator session's readings. Both therefore answer a state by the same code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..core.control import ControlStep, ImpedanceController, TaskReference
from ..core.grasp import pre_contact_steps
from ..core.model import RobotState
from ..core.planner import StabilizationPlan
from ..core.wrist import WristTare

#: readings averaged by a tare on request (the node's ``~/tare`` service)
TARE_SAMPLES = 200

#: ``(level, message)`` with level ``"info"`` or ``"warning"``
EventSink = Callable[[str, str], None]


def _ignore(level: str, message: str) -> None:
    """The default sink: the in-process loop has no log."""


class SessionStep(NamedTuple):
    """What the session answers to one state.

    Attributes
    ----------
    tau : ndarray, shape (n,)
        The joint torques to hold for the next period [N m]; zero in the pre-contact phase.
    t : float
        The plan's time of this state [s]; negative before the contact.
    out : ControlStep or None
        The control law's step; None in the pre-contact phase (nothing is computed).
    reference : TaskReference or None
        The plan's reference at ``t``; None in the pre-contact phase.
    """

    tau: np.ndarray
    t: float
    out: ControlStep | None
    reference: TaskReference | None

    @property
    def pre_contact(self) -> bool:
        return self.out is None


class ControllerSession:
    """The controller's per-state rules around :class:`ImpedanceController`.

    Parameters
    ----------
    controller : ImpedanceController
        The law with its state (tare, predictor, estimate).
    plan : StabilizationPlan
        The reference, with t = 0 at the contact.
    contact_time : float
        ``grasp.contact_time`` [s]: states stamped earlier (from the origin) are answered
        with zero torque, and their wrist readings tare the sensor.
    control_period : float
        [s]; the pre-contact phase is a whole number of periods.
    telemetry_period : float
        [s] of the inputs' clock; 0 = telemetry with every command.
    origin_at_first_state : bool
        False (lock-step): the inputs' clock starts at 0, as the simulator's does. True (a
        real stack, stamps on its own clock): the first state answered is t = 0 of the
        pre-contact phase.
    on_event : callable, optional
        ``(level, message)`` for what a log should say (tared, untared, restarted).
    """

    def __init__(
        self,
        controller: ImpedanceController,
        plan: StabilizationPlan,
        contact_time: float,
        control_period: float,
        telemetry_period: float = 0.0,
        origin_at_first_state: bool = False,
        on_event: EventSink = _ignore,
    ) -> None:
        self.controller, self.plan = controller, plan
        period_ns = int(round(control_period * 1e9))
        self.contact_ns = pre_contact_steps(contact_time, control_period) * period_ns
        self.telemetry_ns = int(round(telemetry_period * 1e9))
        self.origin_at_first_state = origin_at_first_state
        self.on_event = on_event
        self._tare_requested: WristTare | None = None
        self._tare_samples = TARE_SAMPLES
        self._start()

    def _start(self) -> None:
        self.origin_ns: int | None = None if self.origin_at_first_state else 0
        self.tau_prev = np.zeros(self.controller.robot.n_joints)
        self._phase_seen: str | None = None  # "pre-contact" or "untared"
        self._answered_ns: int | None = None
        self._last_telemetry_ns: int | None = None

    def restart(self) -> None:
        """Back to before the contact: plan clock, tare and estimate restart."""
        self.controller.reset()
        self._start()

    def request_tare(self, samples: int = TARE_SAMPLES) -> None:
        """Tare again from the next ``samples`` readings (nothing may touch the sensor)."""
        self._tare_requested, self._tare_samples = WristTare(), int(samples)

    def held_torque(self, efforts: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """The torque the wrist reading was taken under, and whether ``efforts`` was used.

        The joint state's effort when it is there and plausible (finite, within twice the
        URDF limits), else the last command of this run.
        """
        if efforts is None:
            return self.tau_prev, True
        limit = 2 * self.controller.robot.effort_limit
        if np.isfinite(efforts).all() and (np.abs(efforts) <= limit).all():
            return efforts, True
        return self.tau_prev, False

    def step(
        self,
        t_ns: int,
        state: RobotState,
        reading: np.ndarray | None,
        tau_held: np.ndarray,
        wrench_model: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> SessionStep:
        """Answer the state stamped ``t_ns``.

        Parameters
        ----------
        t_ns : int
            The state's stamp [ns of the inputs' clock].
        state : RobotState
            The state as measured.
        reading : ndarray, shape (6,), or None
            The wrist reading at ``t_ns`` in the sensor frame, before the tare; ignored
            without force feedback.
        tau_held : ndarray, shape (n,)
            The torque the reading was taken under (:meth:`held_torque`).
        wrench_model : tuple of ndarray, optional
            The ideal sensor's (F_at_zero, W), for analysis; replaces the reading.

        Returns
        -------
        SessionStep

        Raises
        ------
        ValueError
            When the inputs give no finite torque; the session and the controller are
            unchanged, so later inputs work.
        """
        if self._answered_ns is not None and t_ns < self._answered_ns:
            self.on_event("info", "state stamp went back in time: plan, tare and estimate restart")
            self.restart()
        if self.origin_ns is None:
            self.origin_ns = t_ns
        if not self.controller.settings.force_feedback:
            reading = None
        if self._taring(t_ns, reading):
            self._answered_ns = t_ns
            self.tau_prev = np.zeros(self.controller.robot.n_joints)
            return SessionStep(self.tau_prev, self.plan_time(t_ns), None, None)
        t = self.plan_time(t_ns)
        reference = self.plan.reference(t)
        if wrench_model is not None:
            out = self.controller.step(state, reference, wrench_model=wrench_model)
        else:
            out = self.controller.step(state, reference, reading, tau_held)
        self._answered_ns, self.tau_prev = t_ns, out.tau
        return SessionStep(out.tau, t, out, reference)

    def plan_time(self, t_ns: int) -> float:
        """The plan's time of stamp ``t_ns`` [s] (0 at the contact)."""
        return (t_ns - self.origin_ns - self.contact_ns) * 1e-9

    def _taring(self, t_ns: int, reading: np.ndarray | None) -> bool:
        """The pre-contact phase and the tare on request; True while the state only tares."""
        requested = self._tare_requested
        if reading is not None and requested is not None:
            requested.add(reading)
            if requested.samples >= self._tare_samples:
                self.controller.tare, self._tare_requested = requested, None
                self.on_event("info", f"tared: offset {requested.offset.tolist()}")
        if t_ns - self.origin_ns < self.contact_ns:
            if reading is not None:
                self.controller.tare.add(reading)
            self._phase_seen = self._phase_seen or "pre-contact"
            return True
        if self._phase_seen is None:
            self._phase_seen = "untared"
            if self.controller.settings.force_feedback:
                self.on_event(
                    "warning",
                    f"the first state (t = {t_ns * 1e-9:.3f} s) is past grasp.contact_time: no "
                    "pre-contact phase, the wrist sensor runs untared (call ~/tare when "
                    "nothing touches it)",
                )
        return False

    def telemetry_due(self, t_ns: int) -> bool:
        """Every ``telemetry_period``: on its multiples of the inputs' clock when that clock
        starts at 0 (the simulator's ground truth comes on the same stamps), else once that
        much has passed since the last."""
        if self.telemetry_ns == 0:
            return True
        if not self.origin_at_first_state:
            return t_ns % self.telemetry_ns == 0
        last = self._last_telemetry_ns
        if last is not None and t_ns - last < self.telemetry_ns:
            return False
        self._last_telemetry_ns = t_ns
        return True
