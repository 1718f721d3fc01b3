"""The simulator's rules per control period, without ROS.

One :class:`SimulatorSession` holds what the simulator node and the in-process loop
(:func:`space_robot_impedance.study.loop.closed_loop.run_closed_loop`) both do once a period:
hold the plant at the contact state through the pre-contact phase, read the sensors in
one order (encoders, then the wrist wrench under the held torque), once per step, and
step the plant under the torque that answers the state. Both therefore produce the same
noise sequence and the same states.
"""

from __future__ import annotations

import numpy as np

from ..core.frames import twist_from_child, twist_to_child
from ..core.grasp import pre_contact_steps
from ..core.model import RobotState
from ..core.plant import FreeFloatingPlant
from ..core.sensor import SensorModel


class Measurement:
    """What the sensors read at one step.

    Attributes
    ----------
    step : int
        The step index (0 at the start of the pre-contact phase).
    state : RobotState
        The plant's true state.
    joint_positions, joint_velocities : ndarray, shape (n,)
        The encoders' readings [rad, rad/s].
    base : tuple of ndarray
        The base's navigation: position (3,) and quaternion (x, y, z, w) in ``world``, and
        its twist (6,) in the base's own axes, as ``/base/odom`` carries them.
    wrench : ndarray, shape (6,)
        The wrist reading, sensor frame (force [N], torque about its origin [N m]), taken
        under :attr:`SimulatorSession.held_tau`.
    """

    __slots__ = (
        "step",
        "state",
        "joint_positions",
        "joint_velocities",
        "base",
        "wrench",
        "_measured",
    )

    def __init__(
        self,
        step: int,
        state: RobotState,
        joint_positions: np.ndarray,
        joint_velocities: np.ndarray,
        base: tuple[np.ndarray, np.ndarray, np.ndarray],
        wrench: np.ndarray,
    ) -> None:
        self.step, self.state, self.wrench = step, state, wrench
        self.joint_positions, self.joint_velocities = joint_positions, joint_velocities
        self.base = base
        self._measured: RobotState | None = None

    @property
    def measured(self) -> RobotState:
        """The state as the encoders and the base's navigation read it, the base's twist
        back in ``world`` axes from the navigation's (base axes) as the controller node
        computes it from the odometry, so that both have the same bits. Built on first use:
        the node publishes the readings without it."""
        if self._measured is None:
            position, orientation, twist_child = self.base
            self._measured = RobotState.of_fresh_arrays(
                position,
                orientation,
                twist_from_child(orientation, twist_child),
                self.joint_positions,
                self.joint_velocities,
            )
        return self._measured


class SimulatorSession:
    """The plant, its sensors and the step count of one run.

    Parameters
    ----------
    plant : FreeFloatingPlant
        The plant; its current state is the run's initial state (:meth:`reset` goes back
        to it).
    control_period : float
        [s], a whole number of plant steps.
    contact_time : float
        ``grasp.contact_time`` [s]: the plant is held, and the wrist reads no load (its
        bias and noise only), for this many whole periods.
    sensor : SensorModel, optional
        The encoders and the wrist sensor; None reads the plant exactly.
    """

    def __init__(
        self,
        plant: FreeFloatingPlant,
        control_period: float,
        contact_time: float = 0.0,
        sensor: SensorModel | None = None,
    ) -> None:
        substeps = control_period / plant.dt
        if abs(substeps - round(substeps)) > 1e-9 * substeps:
            raise ValueError(
                f"control_period = {control_period!r} is not a multiple of the plant step "
                f"{plant.dt!r}"
            )
        self.plant, self.sensor = plant, sensor
        self.control_period = float(control_period)
        self.period_ns = int(round(control_period * 1e9))
        self.substeps = int(round(substeps))
        self.contact_steps = pre_contact_steps(contact_time, control_period)
        self.initial_state = plant.state()
        self._start()

    def _start(self) -> None:
        self.step_index = 0
        self.held_tau = np.zeros(self.plant.robot.n_joints)
        self._measurement: Measurement | None = None

    def reset(self) -> None:
        """Back to the initial state: counters, sensor and step count too."""
        self.plant.set_state(self.initial_state)
        self.plant.stop_contacts = self.plant.speed_limit_events = 0
        if self.sensor is not None:
            self.sensor.reset()
        self._start()

    @property
    def sim_ns(self) -> int:
        """The current step's stamp [ns of simulation time]."""
        return self.step_index * self.period_ns

    @property
    def in_contact(self) -> bool:
        """Past the pre-contact phase: the plant moves and the wrist carries the target."""
        return self.step_index >= self.contact_steps

    def measure(self) -> tuple[Measurement, bool]:
        """The sensors' readings at this step, and whether they were read just now.

        The sensors are read once per step (encoders, the base's navigation, then the
        wrist): a state offered again carries the same readings, so the noise sequence does
        not depend on how often a state is published.
        """
        cached = self._measurement
        if cached is not None and cached.step == self.step_index:
            return cached, False
        state = self.plant.state()
        true_wrench = (
            self.plant.internal_wrench(self.held_tau, frame="ee")
            if self.in_contact
            else np.zeros(6)
        )
        base = state.base_position, state.base_orientation, state.base_twist
        if self.sensor is None:
            positions, velocities, wrench = (
                state.joint_positions,
                state.joint_velocities,
                true_wrench,
            )
            base = (*base[:2], twist_to_child(state.base_orientation, state.base_twist))
        else:
            positions, velocities = self.sensor.joints(
                state.joint_positions, state.joint_velocities
            )
            base = self.sensor.base(*base)
            wrench = self.sensor.wrench(true_wrench, self.control_period)
        self._measurement = Measurement(
            self.step_index, state, positions, velocities, base, wrench
        )
        return self._measurement, True

    def advance(self, tau: np.ndarray) -> None:
        """One control period under ``tau`` (held at the contact state before it).

        Raises
        ------
        PlantDiverged
            When the plant's state turns non-finite; the step count stays.
        """
        for _ in range(self.substeps if self.in_contact else 0):
            self.plant.step(tau)
        self.held_tau = tau
        self.step_index += 1
