"""``free_floating_sim``: the plant as a ROS 2 node (a thin adapter over the core's
:class:`~space_robot_impedance.core.plant.FreeFloatingPlant` and :mod:`sim_node.lockstep`).

Publishes, every control period, in simulation time (``/clock`` every ``clock_period`` and
``/target/odom`` every ``target_odom_period`` of it, 0 = every step):

* ``/clock`` (rosgraph_msgs/Clock)
* ``/joint_states`` (sensor_msgs/JointState): URDF joint names in chain order; ``effort``
  is the torque held during the step that ended at this state, i.e. the torque under
  which the wrist wrench below is measured.
* ``/ft_sensor/wrench`` (geometry_msgs/WrenchStamped): the wrench the target exerts on
  the end-effector at this state under the held torque (a causal wrist sensor), frame
  ``ee``, about its origin.
* ``/base/odom``, ``/target/odom`` (nav_msgs/Odometry): ``world`` -> ``base_link`` /
  ``target`` (the target's centre of mass, principal axes); twist in the child frame.
* ``~/status`` (std_msgs/String, JSON): step, sim time, the wall time since the first step
  (frozen at max_sim_time), counters; on change and at 1 Hz.
* ``/robot_description`` (transient local), ``~/markers`` at ``markers_rate``, and, where
  tf2_msgs is importable, ``/tf`` ``world`` -> ``base_link`` at the same rate.

Subscribes ``/effort_controller/commands`` (std_msgs/Float64MultiArray, torques in
``/joint_states`` order). Services (std_srvs/Trigger): ``~/reset``, ``~/pause``, ``~/resume``.

Lock-step (default): after publishing state k the sim waits for the command that answers
it (tagged with its stamp), then integrates one control period and publishes state k+1. A
command tagged with the stamp of another state is dropped (counted ``stale_commands``); an
untagged or malformed one is nobody's answer (``foreign_commands``): neither takes a step.
An answer late by ``command_timeout`` is warned and the state offered again (after 2x, 4x,
... that, at most 6 times: ``late_answers``; /diagnostics WARN while it waits, ERROR once
the offers are spent). Another simulator on the graph (a second publisher of both
``/joint_states`` and ``/clock``) before the first command makes the sim refuse to start
(exit 2), and so does, before its first step, a command answering a stamp it never
published; during a run another simulator is an ERROR on /diagnostics.

Until the first command ever arrives the sim holds state 0, published once a command
publisher exists and ``wait_for_subscribers`` readers are matched (so a recorder sees
state 0), and again to each reader that matches later (so a controller may start later).
After that, with no controller matched (it died), no answer within ``command_timeout``
(wall clock) means one period with zero torque (counted ``timeouts``, warned). A rejected
tagged answer (wrong length, NaN/inf) answers its step with the last valid torque held
(counted ``rejected_commands``); torques beyond the URDF effort limits are saturated
(counted ``saturated_commands``).

Free-running: a wall-clock timer steps at the control period with the latest valid
command held (zero-order hold).

Pre-contact phase: for the first ``grasp.contact_time`` of sim time the plant is held at the
contact state and the wrist sensor reads no load (its bias and noise only), so that the
controller can tare it; the grasp, the plan's t = 0, happens at ``grasp.contact_time``.

A non-finite state stops the stepping (``diverged``), logged once; the services stay up.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import pinocchio as pin
from rclpy.clock import Clock as RclpyClock
from rclpy.clock import ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from space_robot_impedance import topics
from space_robot_impedance.core.frames import twist_to_child
from space_robot_impedance.core.plant import PlantDiverged
from space_robot_impedance.core.visual import CaptureShapes
from space_robot_impedance.params.common import urdf_file
from space_robot_impedance.params.controller import CONTROLLER_PARAMETERS
from space_robot_impedance.params.sim import SIM_PARAMETERS, SimConfig
from space_robot_impedance.protocol import templates
from space_robot_impedance.ros import conversions as conv
from space_robot_impedance.ros.diagnostics import Diagnostics, Health
from space_robot_impedance.ros.inputs import CommandReader
from space_robot_impedance.ros.node_main import ThrottledWarnings, run_node
from space_robot_impedance.ros.params import declare_and_read
from space_robot_impedance.ros.qos import LATCHED_QOS, publisher, subscription
from space_robot_impedance.session.simulator import Measurement, SimulatorSession

from .lockstep import MAX_REOFFERS, REOFFER_TIMEOUTS, CommandPairing, Overdue

try:
    from tf2_msgs.msg import TFMessage
except ImportError:  # no tf2_msgs wheel on PyPI: the markers show the capture instead
    TFMessage = None

#: the counters whose growth is a WARN on /diagnostics (late answers are waited for and
#: repeated states are offered again: normal on a loaded machine, and logged)
DIAGNOSTIC_WARNINGS = (
    tuple(
        c
        for c in topics.SIM_COUNTERS
        if c != "late_answers" and c not in topics.RECORDING_COUNTERS
    )
    + topics.PLANT_COUNTERS
)


#: exit_at_end: the longest wait for the readers to acknowledge the last messages [s]
EXIT_ACK_TIMEOUT = 5.0


def _on_grid(ns: int, period_ns: int) -> bool:
    """A topic with a sim-time period (0 = every step) is due at ``ns``."""
    return period_ns == 0 or ns % period_ns == 0


class FreeFloatingSimNode(Node):
    """The plant node. ``**kwargs`` go to ``rclpy.node.Node`` (e.g. parameter_overrides)."""

    NODE_NAME = topics.SIM_NODE
    PARAMETERS = SIM_PARAMETERS

    def __init__(self, **kwargs) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        self._warn = ThrottledWarnings(self.get_logger())
        self.config = SimConfig.from_params(
            declare_and_read(self, self.PARAMETERS, foreign=CONTROLLER_PARAMETERS)
        )
        self._configure(self.config)
        self.pairing = CommandPairing(
            self.robot.effort_limit,
            self.command_timeout,
            int(round(self.config.values["max_command_age"] * 1e9)),
        )
        self._state_pub = publisher(self, topics.JOINT_STATES)
        self._wrench_pub = publisher(self, topics.WRIST_WRENCH)
        self._base_pub = publisher(self, topics.BASE_ODOM)
        self._target_pub = publisher(self, topics.TARGET_ODOM)
        self._clock_pub = publisher(self, topics.CLOCK)
        self._status_pub = publisher(self, topics.SIM_STATUS, name="~/status")
        self._markers_pub = publisher(self, topics.MARKERS, name="~/markers")
        # where tf2_msgs is importable (a full ROS install; the PyPI install has no wheel)
        self._tf_pub = (
            self.create_publisher(TFMessage, topics.TF.relative, 100) if TFMessage else None
        )
        description = publisher(self, topics.ROBOT_DESCRIPTION, LATCHED_QOS)
        description.publish(String(data=self.description))
        self._true_state_pub, self._true_base_pub = (
            (None, None)
            if self.sensor.ideal
            else (
                publisher(self, topics.TRUE_JOINT_STATES, name="~/ground_truth/joint_states"),
                publisher(self, topics.TRUE_BASE_ODOM, name="~/ground_truth/base/odom"),
            )
        )
        subscription(self, topics.COMMANDS, self._on_command, raw=True)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/pause", lambda req, res: self._set_paused(True, res))
        self.create_service(Trigger, "~/resume", lambda req, res: self._set_paused(False, res))
        self.paused = False
        self.done = False  # run_node ends the process once it is set, with exit_code
        self.exit_code = 0
        self._other_plants: list[str] = []  # other publishers of /joint_states
        self._answer_sources: list[str] = []  # the publishers of commands, when not one
        self._readers_left_said = False
        self._reset(offer=False)  # state 0 is offered once a controller is there
        # wall-clock timers: this node is the source of simulation time (use_sim_time would
        # make its timers wait on a /clock that only it publishes)
        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        if self.mode == "lockstep":
            self.create_timer(min(0.01, self.command_timeout / 5), self._watchdog, clock=steady)
        else:
            self.create_timer(self.control_period_ns * 1e-9, self._free_running_tick, clock=steady)
        self.create_timer(1.0, self._on_status_timer, clock=steady)
        self._diagnostics = Diagnostics(self, self._health, DIAGNOSTIC_WARNINGS)
        if self.mode != "lockstep" and self.clock_ns > self.control_period_ns:
            self.get_logger().warning(
                f"free-running with clock_period = {self.clock_ns * 1e-9:g} s: timers on "
                "simulation time (a 'latest' controller's) fire at most that often; set "
                "clock_period: 0.0 for one /clock per step"
            )
        self.get_logger().info(
            f"{self.mode}, control period {self.control_period_ns * 1e-6:g} ms, "
            f"{self.session.substeps} RK4 step(s) per period, robot {self.robot.n_joints} "
            f"joints from {self.urdf}, target {self.target.mass:g} kg, max_sim_time "
            f"{self.max_sim_ns * 1e-9:g} s"
        )

    @property
    def counters(self) -> dict[str, int]:
        return self.pairing.counters

    # --- configuration ------------------------------------------------------------

    def _configure(self, config: SimConfig) -> None:
        p = config.values
        self.robot, self.target, self.sensor = config.robot, config.target, config.sensor
        self.control_period_ns = config.control_period_ns
        self.mode, self.command_timeout = p["mode"], p["command_timeout"]
        self.max_sim_ns = int(round(p["max_sim_time"] * 1e9))
        self.ground_truth_ns, self.target_odom_ns, self.clock_ns = (
            int(round(p[name] * 1e9))
            for name in ("ground_truth_period", "target_odom_period", "clock_period")
        )
        self.world_frame, self.ee_frame = p["world_frame"], p["ee_frame"]
        self.urdf = urdf_file(p)
        self.plant = config.make_plant()
        self.session = SimulatorSession(
            self.plant, p["control_period"], p["grasp.contact_time"], self.sensor
        )
        self.shapes = CaptureShapes(self.plant.compound)
        self.description = config.robot_description(self.shapes)
        rate = p["markers_rate"]
        self.markers_ns = int(round(1e9 / rate)) if rate > 0 else 0
        # the per-step messages as serialized templates: a fifth of the publishing cost
        self._templates = {
            "clock": templates.clock_template(),
            "joints": templates.joint_state_template(self.robot.joint_names),
            "wrench": templates.wrench_template(self.ee_frame),
            "base": templates.odometry_template(self.world_frame, self.robot.base_link),
            "target": templates.odometry_template(self.world_frame, "target"),
        }
        self._commands = CommandReader(self.robot.n_joints)

    # --- stepping -----------------------------------------------------------------

    def _reset(self, offer: bool = True) -> None:
        self.session.reset()
        self._next_markers_ns = 0
        self._published: tuple | None = None
        self.pairing.reset()
        self.diverged = False
        # wall clock of the first step and of reaching max_sim_time: the run's real-time
        # factor, which the status's 1 Hz would blur by up to a second
        self._stepping_since: float | None = None
        self._finished_at: float | None = None
        if offer:
            self.pairing.offered_now(self._state_pub.get_subscription_count())
            self._publish_state()

    @property
    def sim_ns(self) -> int:
        return self.session.sim_ns

    @property
    def finished(self) -> bool:
        return self.max_sim_ns > 0 and self.sim_ns >= self.max_sim_ns

    def _can_step(self) -> bool:
        return not (self.paused or self.diverged or self.finished)

    def _advance(self, tau: np.ndarray) -> None:
        if self._stepping_since is None:
            self._stepping_since = time.monotonic()
        self.pairing.stepped(self.sim_ns)
        try:
            self.session.advance(tau)
        except PlantDiverged as error:
            self.diverged = True
            self.get_logger().error(f"the plant diverged: {error}; stepping stopped, call ~/reset")
            self._publish_status()
            return
        self._publish_state()
        if self.finished:
            self._finished_at = time.monotonic()
            self.get_logger().info(f"reached max_sim_time at step {self.session.step_index}")
            self._publish_status()
            if self.config.values["exit_at_end"]:
                self._exit_when_delivered()

    def _exit_when_delivered(self) -> None:
        """End the process (``done``) once every reader has the run's last messages."""
        for pub in (self._state_pub, self._wrench_pub, self._base_pub, self._status_pub):
            pub.wait_for_all_acked(Duration(seconds=EXIT_ACK_TIMEOUT))
        self.get_logger().info("exit_at_end: the run is over, exiting")
        self.done = True

    def _on_command(self, raw: bytes) -> None:
        tau, answers_ns = self._commands.read(raw)
        if self.mode == "free_running":
            self._warn(self.pairing.on_free_running_command(tau, answers_ns, self.sim_ns))
            return
        if self.pairing.answers_another_plant(answers_ns, self.sim_ns):
            self._refuse_to_start(
                f"a controller answers t = {answers_ns * 1e-9:.3f} s, a state this one never "
                "published"
            )
            return
        if (self.diverged or self.finished) and answers_ns is not None:
            return  # nothing more to answer; an untagged command is still counted as foreign
        tau, warning = self.pairing.on_command(tau, answers_ns, self.sim_ns)
        self._warn(warning)
        if tau is None:
            return
        if self.paused:
            self.pairing.pending = tau  # applied on resume: a pause costs no step
        else:
            self._advance(tau)

    def _publishing_nodes(self, topic: topics.Topic) -> list[str]:
        """The node of each publisher of ``topic`` (this one among them), one per publisher."""
        name = self.resolve_topic_name(topic.relative)
        return sorted(
            f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            for i in self.get_publishers_info_by_topic(name)
        )

    def _watch_graph(self) -> None:
        """Another simulator -- a second source of both the joint states and the clock (a
        plant, a bag played with its clock) -- ends this one before its first command and is
        an ERROR after it: one plant per graph. A stray publisher of joint states alone is
        the controller's to check. More than one publisher of commands is said (only tagged
        answers take a step)."""
        clocks = self._publishing_nodes(topics.CLOCK)
        states = self._publishing_nodes(topics.JOINT_STATES)
        others = sorted(set(clocks) | set(states)) if len(clocks) > 1 and len(states) > 1 else []
        if others and not self.pairing.first_command_seen:
            self._refuse_to_start(
                f"{len(states)} publishers of {topics.JOINT_STATES.name} and {len(clocks)} of "
                f"{topics.CLOCK.name} ({', '.join(others)})"
            )
        elif others and others != self._other_plants:
            self.get_logger().error(
                f"another simulator on this graph ({', '.join(others)}): its states and this "
                "one's reach the controller on the same topics"
            )
        self._other_plants = others
        commands = self._publishing_nodes(topics.COMMANDS)
        sources = commands if len(commands) > 1 else []
        if sources and sources != self._answer_sources:
            self.get_logger().warning(
                f"{len(commands)} publishers of {topics.COMMANDS.name} ({', '.join(commands)}): "
                "only a command tagged with the awaited state's stamp takes a step"
            )
        self._answer_sources = sources

    def _refuse_to_start(self, evidence: str) -> None:
        if self.done:
            return
        self.get_logger().error(
            f"another simulator on this graph: {evidence}; one plant per graph: start this "
            "one in another ROS_DOMAIN_ID or namespace. Not starting"
        )
        self.exit_code, self.done = 2, True

    def _watchdog(self) -> None:
        if not self._can_step():
            return
        if not self.pairing.first_command_seen:  # nothing is overdue before it
            self._watch_graph()
            if self.done:
                return
            offered_before = self.pairing.offered
            # the graph is queried only until then: at 100 Hz all run long it takes ~4 % of
            # the simulator's busy time
            if self.pairing.should_offer_first_state(
                self._state_pub.get_subscription_count(), self._subscribers_ready()
            ):
                if offered_before:
                    self.get_logger().info(
                        f"no answer to t = 0 within {REOFFER_TIMEOUTS * self.command_timeout:g}"
                        " s: state 0 offered again (a reader that saw it records it twice)"
                    )
                self._publish_state()
            return
        if self.pairing.should_publish_again(self._state_pub.get_subscription_count()):
            self.get_logger().info(
                f"a reader matched while t = {self.sim_ns * 1e-9:.3f} s awaits its answer: "
                "state published again"
            )
            self._publish_state(again=True)
            return
        action = self.pairing.overdue(self._controller_matched)
        t = self.sim_ns * 1e-9
        if action is Overdue.WARN:
            waited = self.command_timeout * 2 ** (self.pairing.warnings_sent - 1)
            self.get_logger().warning(
                f"still waiting for the answer to t = {t:.3f} s after {waited:g} s "
                f"({self.counters['late_answers']} late so far): lock-step waits while a "
                f"controller is matched; state offered again "
                f"({self.pairing.warnings_sent} of {MAX_REOFFERS})"
            )
            self._publish_state(again=True)
        elif action is Overdue.STALLED:
            self.get_logger().error(self._stalled_text())
        elif action is Overdue.ZERO_TORQUE:
            self._warn(
                f"no controller matched and no command for t = {t:.3f} s within "
                f"{self.command_timeout:g} s ({self.counters['timeouts']} so far): zero torque"
            )
            self._advance(np.zeros(self.robot.n_joints))

    def _stalled_text(self) -> str:
        return (
            f"no answer to t = {self.sim_ns * 1e-9:.3f} s after {MAX_REOFFERS} offers: a "
            f"controller is matched on {topics.COMMANDS.name} but does not answer; waiting"
        )

    def _controller_matched(self) -> bool:
        return self.count_publishers(topics.COMMANDS.relative) > 0

    def _subscribers_ready(self) -> bool:
        """A controller is there, and everyone who waits for state 0 is matched."""
        wanted = self.config.values["wait_for_subscribers"]
        others = (self._wrench_pub, self._base_pub, self._target_pub, self._clock_pub)
        return (
            self._controller_matched()
            and self._state_pub.get_subscription_count() >= wanted
            and all(pub.get_subscription_count() >= wanted - 1 for pub in others)
        )

    def _free_running_tick(self) -> None:
        if self._can_step():
            self._advance(self.pairing.free_running_torque(self.sim_ns))

    # --- publishing ---------------------------------------------------------------

    def _publish_state(self, again: bool = False) -> None:
        """Publish the state of this step: the controller's three inputs first (in
        lock-step it computes while the rest is published), then the clock, the ground truth
        and the visuals, each on its own grid. The sensors are read once per step: a state
        published again (a re-offer) carries the same readings, so the noise sequence is the
        in-process runner's whatever the graph does."""
        ns = self.sim_ns
        if not again:
            self.pairing.state_published(self._state_pub.get_subscription_count())
        reading, fresh = self.session.measure()
        if fresh:
            self._published = self._serialize(ns, reading)
        else:  # the same stamp twice: a bag's reader tells repeats from losses by it
            self.counters["repeated_states"] += 1
            self.pairing.offered_again(ns)
        joints, wrench, base, true_base = self._published
        state, held_tau = reading.state, self.session.held_tau
        self._state_pub.publish(joints)
        self._wrench_pub.publish(wrench)
        self._base_pub.publish(base)
        t = self._templates
        if _on_grid(ns, self.clock_ns):
            self._clock_pub.publish(t["clock"].serialize(ns))
        if self._true_state_pub is not None and _on_grid(ns, self.ground_truth_ns):
            self._true_state_pub.publish(
                t["joints"].serialize(
                    ns,
                    position=state.joint_positions,
                    velocity=state.joint_velocities,
                    effort=held_tau,
                )
            )
            self._true_base_pub.publish(true_base)
        if _on_grid(ns, self.target_odom_ns):
            target_pose, target_twist = conv.odometry_fields(*self.plant.target_pose_twist())
            self._target_pub.publish(
                t["target"].serialize(ns, pose=target_pose, twist=target_twist)
            )
        if self.markers_ns and ns >= self._next_markers_ns and not again:
            self._next_markers_ns = ns + self.markers_ns
            shapes = self.shapes.shapes(self.plant.q)
            self._markers_pub.publish(conv.marker_array_message(ns, self.world_frame, shapes))
            if self._tf_pub is not None:  # the target's frame comes from the description
                odometry = conv.odometry_message(  # the true base: what RViz shows is the plant
                    ns,
                    self.world_frame,
                    self.robot.base_link,
                    pin.XYZQUATToSE3(np.r_[state.base_position, state.base_orientation]),
                    state.base_twist,
                )
                self._tf_pub.publish(
                    TFMessage(transforms=[conv.transform_from_odometry(odometry)])
                )

    def _serialize(self, ns: int, reading: Measurement) -> tuple:
        """The serialized controller inputs of the state at ``ns`` (:mod:`.templates`:
        joints, wrench, base odometry) as the sensors read them, and the base's true
        odometry where it is published (the sensor model has errors)."""
        t, state = self._templates, reading.state
        position, orientation, twist_child = reading.base
        true_base = None
        if self._true_base_pub is not None:
            true_base = t["base"].serialize(
                ns,
                pose=np.concatenate([state.base_position, state.base_orientation]),
                twist=twist_to_child(state.base_orientation, state.base_twist),
            )
        return (
            t["joints"].serialize(
                ns,
                position=reading.joint_positions,
                velocity=reading.joint_velocities,
                effort=self.session.held_tau,
            ),
            t["wrench"].serialize(ns, wrench=reading.wrench),
            t["base"].serialize(
                ns, pose=np.concatenate([position, orientation]), twist=twist_child
            ),
            true_base,
        )

    @property
    def stepping_wall_time(self) -> float:
        """Wall-clock seconds from the first step to now, or to max_sim_time once reached
        (pauses included); 0 before the first step."""
        if self._stepping_since is None:
            return 0.0
        return (self._finished_at or time.monotonic()) - self._stepping_since

    def status(self) -> dict:
        return {
            "step": self.session.step_index,
            "sim_time": self.sim_ns * 1e-9,
            "stepping_wall_time": self.stepping_wall_time,
            "mode": self.mode,
            "paused": self.paused,
            "diverged": self.diverged,
            "finished": self.finished,
            "waiting_for_first_command": not self.pairing.first_command_seen,
            **self.counters,
            "stop_contacts": self.plant.stop_contacts,
            "speed_limit_events": self.plant.speed_limit_events,
        }

    def _health(self) -> Health:
        """For /diagnostics: the status's counters and state; ERROR once the plant diverged,
        while a run is stalled or shares its graph with another plant; WARN while an answer
        is late or more than one node publishes commands."""
        status = self.status()
        counters = {k: status.pop(k) for k in (*topics.SIM_COUNTERS, *topics.PLANT_COUNTERS)}
        errors, warnings = [], []
        if self.diverged:
            errors.append("the plant diverged: stepping stopped, call ~/reset")
        if self.pairing.stalled:
            errors.append(self._stalled_text())
        left = self._readers_left()
        if left:
            errors.append(left)
        if self._other_plants:
            errors.append(
                f"another plant on this graph: publishers of {topics.JOINT_STATES.name} "
                f"{', '.join(self._other_plants)}"
            )
        waited = self.pairing.waited()
        if self.mode == "lockstep" and self._can_step() and waited >= self.command_timeout:
            warnings.append(
                f"waiting {waited:.1f} s for the answer to t = {self.sim_ns * 1e-9:.3f} s"
            )
        if self._answer_sources:
            warnings.append(
                f"{len(self._answer_sources)} publishers of {topics.COMMANDS.name}: "
                f"{', '.join(self._answer_sources)}"
            )
        return Health(
            counters=counters,
            values=status,
            error="; ".join(errors) or None,
            warnings=warnings,
        )

    def _publish_status(self) -> None:
        self._status_pub.publish(String(data=json.dumps(self.status())))

    def _on_status_timer(self) -> None:
        if self.pairing.first_command_seen:  # before it, the watchdog looks at the graph
            self._watch_graph()
            left = self._readers_left()
            if left and not self._readers_left_said:
                self.get_logger().error(left)
            self._readers_left_said = bool(left)
        self._publish_status()

    def _readers_left(self) -> str | None:
        """Said while a run steps with fewer readers of the states than it waited for (a
        recorder that stopped on a full disk, a controller that died): what they miss is
        lost to them."""
        wanted = self.config.values["wait_for_subscribers"]
        readers = self._state_pub.get_subscription_count()
        if self.finished or not self.pairing.first_command_seen or readers >= wanted:
            return None
        return (
            f"{readers} readers of {topics.JOINT_STATES.name} of the {wanted} the run waited "
            "for (wait_for_subscribers): a reader left mid-run (a recorder that stopped?)"
        )

    # --- services -----------------------------------------------------------------

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset()
        self._publish_status()
        response.success, response.message = True, "reset to the contact state, t = 0"
        return response

    def hold(self) -> None:
        """Step no more, for good (a composed process is being stopped): an answer that
        comes is kept, as while paused."""
        self.paused = True

    def _set_paused(self, paused: bool, response: Trigger.Response) -> Trigger.Response:
        was_paused, self.paused = self.paused, paused
        self.pairing.state_published()
        if was_paused and not paused and self.mode == "lockstep" and self._can_step():
            pending, self.pairing.pending = self.pairing.pending, None
            if pending is not None:
                self._advance(pending)  # the answer that came while paused
            elif self.pairing.first_command_seen:
                self._publish_state()  # in case the answer was lost; the controller re-sends it
        self._publish_status()
        response.success, response.message = True, "paused" if paused else "resumed"
        return response


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(FreeFloatingSimNode, args))


if __name__ == "__main__":
    main()
