"""``impedance_controller``: the paper's impedance controller as a ROS 2 node (thin adapter).

Subscribes ``/joint_states``, ``/base/odom`` and, with force feedback, ``/ft_sensor/wrench``
(frame ``ee``). When all inputs of one simulation stamp have arrived it answers that
state with one torque command on ``/effort_controller/commands`` (tagged with the stamp
it answers, see :mod:`space_robot_impedance.ros.conversions`) and publishes telemetry,
stamped with the state's time, every ``telemetry_period`` of simulation time:

* ``/impedance/pose``, ``/impedance/pose_desired`` (PoseStamped, task frame: ``base_link``
  or ``world``)
* ``/impedance/twist``, ``/impedance/twist_desired`` (TwistStamped, task frame axes)
* ``/impedance/wrench_used`` (WrenchStamped, world axes about the ee origin)
* ``/impedance/nominal_wrench`` (WrenchStamped, frame ``ee``) and
  ``/impedance/base_pose_nominal`` (PoseStamped, ``world``): the planner's prediction from
  the estimated target, the "desired" lines of Figs. 5 and 6.

and, at the contact and on every update of the identification (once a window),
``/impedance/estimated_inertia`` (InertiaStamped, frame ``ee``) and its covariance,
``/impedance/estimated_inertia_covariance`` (Float64MultiArray, 10 x 10).

Inputs are checked as they come, each on its own: a non-finite value, a joint state with
missing fields, an orientation that is not a unit quaternion, a wrench in another frame than
``ee_frame`` or beyond ``wrench_limit``, a sample stamped more than ``max_stamp_jump`` after
the last state answered, or a second, different sample of one stamp is dropped, counted
(``dropped_inputs``) and warned (throttled), and never displaces the good sample of its
stamp (:class:`~space_robot_impedance.protocol.sync.ExactStampSync`); nothing is commanded
before the first complete state; inputs whose stamps lag the joint state by more than
``state_timeout`` are stale. Two different samples of one stamp (two plants on one graph)
are an ERROR on ``/diagnostics``, and no state is answered until none has come for
``input_timeout``; more than one publisher of ``/joint_states`` is a WARN. A state stamp
that goes back in time (the simulator was reset) restarts the plan, the tare and the
inertia estimate.

Pre-contact phase: states stamped before ``grasp.contact_time`` are answered with zero
torque and their wrist readings tare the sensor (the plan's t = 0 is the contact). A
controller whose first state is already past it warns once and runs untared; it never
waits for one. Service ``~/tare`` (std_srvs/Trigger) re-tares from the next 200 readings
(nothing may touch the sensor meanwhile).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pinocchio as pin
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_srvs.srv import Trigger

from .. import topics
from ..core.control import ControlStep, TaskReference
from ..core.model import RobotState
from ..core.planner import NominalPredictor, expected_contact_state
from ..params.common import urdf_file
from ..params.controller import CONTROLLER_PARAMETERS, ControllerConfig, settings_from_params
from ..params.schema import ParameterError
from ..params.sim import SIM_PARAMETERS
from ..protocol import templates
from ..protocol.sync import ExactStampSync, LatestSync
from ..session.controller import TARE_SAMPLES, ControllerSession
from . import conversions as conv
from .diagnostics import Diagnostics, Health
from .inputs import InputReader
from .node_main import ThrottledWarnings, run_node
from .params import current_values, declare_and_read, live_update_validator
from .qos import INPUT_QOS, publisher, subscription

NOMINAL_DT = 0.02
#: the counters whose growth is a WARN on /diagnostics
DIAGNOSTIC_WARNINGS = (
    "stale_inputs",
    "dropped_inputs",
    "saturated_commands",
    "damped_steps",
    "failed_steps",
)


class ImpedanceControllerBase:
    """What both controller nodes do, on a ``rclpy`` Node (``self``): the parameters
    declared at construction; :meth:`_configure` builds the model, the plan and the
    inputs; :meth:`_start_commanding` and :meth:`_stop_commanding` open and close the
    command publisher (a simulator sees a controller only while it commands)."""

    NODE_NAME = topics.CONTROLLER_NODE
    PARAMETERS = CONTROLLER_PARAMETERS

    def _declare(self) -> None:
        self._warn = ThrottledWarnings(self.get_logger())
        self.values = declare_and_read(self, self.PARAMETERS, foreign=SIM_PARAMETERS)
        self.config: ControllerConfig | None = None
        self._command_pub = None
        # once a node, however often it is configured
        self.add_on_set_parameters_callback(
            live_update_validator(
                CONTROLLER_PARAMETERS,
                cross_check=self._check_settings,
                current=lambda: self.values,
            )
        )
        self.add_post_set_parameters_callback(self._apply_parameters)

    def _configure(self) -> None:
        """Raises ParameterError (or RobotModelError) for a configuration it cannot use."""
        self.values = current_values(self, self.PARAMETERS)
        self.config = ControllerConfig.from_params(self.values)
        self.robot = self.config.robot
        self.controller = self.config.make_controller()
        self.plan = self.config.make_plan()
        for violation in self.config.plan_violations:
            self.get_logger().warning(
                f"infeasible plan (planner.on_infeasible: warn): {violation}"
            )
        # all of it before the first answer: extended in the run instead (one step every 20
        # ms), it costs lock-step ~12 % of its real-time factor
        horizon = self.values["nominal_horizon"]
        predictor = NominalPredictor(
            self.robot,
            self.config.estimated_target,
            self.config.grasp,
            self.plan,
            horizon,
            NOMINAL_DT,
        )
        try:
            self.nominal = predictor.until(horizon)
        except ValueError as error:  # an infeasible plan run anyway: the nominal ends there
            self.get_logger().warning(f"the nominal prediction stops: {error}")
            self.nominal = predictor.until(horizon)
        self.controller.warm_up(
            expected_contact_state(self.robot, self.config.estimated_target, self.config.grasp),
            self.plan.reference(0.0),
        )
        self.ee_frame, self.world_frame = self.values["ee_frame"], self.values["world_frame"]
        self.task_frame_id = (
            self.robot.base_link if self.config.settings.task_frame == "base" else self.world_frame
        )
        self.latest_mode = self.values["sync"] == "latest"
        self.sync = (
            LatestSync(
                {kind: int(self.values[f"max_age.{kind}"] * 1e9) for kind in LatestSync.KINDS}
            )
            if self.latest_mode
            else ExactStampSync(
                int(self.values["state_timeout"] * 1e9), int(self.values["max_stamp_jump"] * 1e9)
            )
        )
        # in 'latest' (a real stack, stamps on its own clock) t = 0 is the first state
        self.session = ControllerSession(
            self.controller,
            self.plan,
            self.values["grasp.contact_time"],
            self.values["control_period"],
            self.values["telemetry_period"],
            origin_at_first_state=self.latest_mode,
            on_event=self._log_event,
        )
        self.create_service(Trigger, "~/tare", self._on_tare)
        self._last_command = None
        self._last_state_wall, self._silence_reported = 0.0, False
        self._jumped = False  # a sample beyond max_stamp_jump came since the last good state
        self._state_publishers: list[str] = []  # the nodes publishing /joint_states, if not one
        self._conflict_at = -float("inf")  # wall clock of the last two samples of one stamp
        # inputs taken as bytes and kept by stamp (sync); a controller that falls behind a
        # free-running plant works through at most INPUT_QOS's depth of each
        self.inputs = InputReader(
            self.robot.joint_names, self.world_frame, self.robot.base_link, self.ee_frame
        )
        subscription(self, topics.JOINT_STATES, self._on_joints, INPUT_QOS, raw=True)
        subscription(self, topics.BASE_ODOM, self._on_base, INPUT_QOS, raw=True)
        subscription(self, topics.WRIST_WRENCH, self._on_wrench, INPUT_QOS, raw=True)
        self._telemetry = {topic.name: publisher(self, topic) for topic in topics.TELEMETRY_TOPICS}
        self._estimate_pub = publisher(self, topics.ESTIMATED_INERTIA)
        self._covariance_pub = publisher(self, topics.ESTIMATED_INERTIA_COVARIANCE)
        self._estimate_updates: int | None = None  # the estimate last published
        # serialized once per frame, written at their offsets (as the simulator's messages)
        self._task_pose = templates.pose_stamped_template(self.task_frame_id)
        self._task_twist = templates.twist_stamped_template(self.task_frame_id)
        self._world_pose = templates.pose_stamped_template(self.world_frame)
        self._world_wrench = templates.wrench_template(self.world_frame)
        self._ee_wrench = templates.wrench_template(self.ee_frame)
        self._command_template = templates.command_template(self.robot.n_joints)
        self.counts = dict.fromkeys(topics.CONTROLLER_COUNTERS, 0)
        self._nonfinite_state = False
        self._watched_at = time.monotonic()
        self._diagnostics = Diagnostics(self, self._health, DIAGNOSTIC_WARNINGS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.latest_mode:  # the node's clock: simulation time with use_sim_time
            self.create_timer(self.values["control_period"], self._try_answer)
        else:
            self.create_timer(0.01, self._try_answer, clock=steady)
        self.create_timer(0.5, self._watch_inputs, clock=steady)
        s = self.config.settings
        self.get_logger().info(
            f"task frame {s.task_frame}, force feedback {s.force_feedback}, wrench prediction "
            f"{s.wrench_prediction}, null-space damping {s.nullspace_damping:g}, Lambda_d "
            f"{s.gains.Lambda_d.tolist()}, D_d {s.gains.D_d.tolist()}, K_d "
            f"{s.gains.K_d.tolist()}, "
            f"plan {self.plan.duration:g} s, estimated target "
            f"{self.config.estimated_target.mass:g} kg, robot {self.robot.n_joints} joints from "
            f"{urdf_file(self.values)}"
        )

    def _start_commanding(self) -> None:
        """Open the command publisher: the simulator offers its state once it sees it. Only
        inputs that come from now on are answered (none held from before)."""
        self.sync.clear()
        self._matched = False
        self._command_pub = publisher(self, topics.COMMANDS)

    def _stop_commanding(self) -> None:
        """Close the command publisher: the simulator sees no controller (and does what it
        does with none); the inputs are still taken and checked."""
        if self._command_pub is not None:
            self.destroy_publisher(self._command_pub)
            self._command_pub = None

    # --- live parameters ----------------------------------------------------------

    @staticmethod
    def _check_settings(values: dict) -> str | None:
        try:
            settings_from_params(values)
        except ParameterError as error:
            return str(error)
        return None

    def _apply_parameters(self, parameters) -> None:
        for parameter in parameters:
            value = parameter.value
            self.values[parameter.name] = (
                list(value) if not isinstance(value, (bool, int, float, str)) else value
            )
        if self.config is not None:  # else the next configure reads them
            self.controller.settings = settings_from_params(self.values)
        self.get_logger().info(
            "parameters set: " + ", ".join(f"{p.name} = {self.values[p.name]}" for p in parameters)
        )

    # --- inputs -------------------------------------------------------------------

    def _on_joints(self, raw: bytes) -> None:
        try:
            ns, joints = self.inputs.joints(raw)
        except ValueError as error:  # a joint or a field missing
            self._dropped(f"joint state dropped: {error}")
            return
        if not (np.isfinite(joints.positions).all() and np.isfinite(joints.velocities).all()):
            # the simulator stops on a non-finite state: a diverged plant, or a stray sample
            self._nonfinite_state = True
            self._dropped(f"non-finite joint state at t = {ns * 1e-9:.3f} s dropped")
            return
        if self._put("joints", ns, joints):
            self._last_state_wall = time.monotonic()
            self._nonfinite_state = self._jumped = False

    def _on_base(self, raw: bytes) -> None:
        ns, base = self.inputs.base(raw)
        if not all(np.isfinite(field).all() for field in base):
            self._dropped(f"non-finite base odometry at t = {ns * 1e-9:.3f} s dropped")
            return
        try:
            conv.check_unit_quaternion(base.orientation)
        except ValueError as error:
            self._dropped(f"base odometry at t = {ns * 1e-9:.3f} s dropped: {error}")
            return
        self._put("base", ns, base)

    def _put(self, kind: str, ns: int, value) -> bool:
        """Keep the input (False if the synchronizer refused it); in lock-step, answer as
        soon as a state is complete (in 'latest' the control timer answers)."""
        refused = self.sync.put(kind, ns, value)
        if refused:
            self._jumped |= "max_stamp_jump" in refused
            if "two sources" in refused:
                self._conflict_at = time.monotonic()
            self._dropped(f"{kind} dropped: {refused}")
            return False
        if not self.latest_mode:
            self._try_answer()
        return True

    def _dropped(self, warning: str) -> None:
        self._count("dropped_inputs")
        self._warn(warning)

    def _on_wrench(self, raw: bytes) -> None:
        ns, (frame, wrench) = self.inputs.wrench(raw)
        if frame != self.ee_frame:
            self._dropped(
                f"wrench in frame '{frame}' rejected: the sensor frame is '{self.ee_frame}'"
            )
        elif not np.isfinite(wrench).all():
            self._dropped("non-finite wrench dropped")
        elif (np.abs(wrench) > self.values["wrench_limit"]).any():
            self._dropped(
                f"wrench {wrench.tolist()} beyond wrench_limit = {self.values['wrench_limit']:g} "
                "dropped (not a sensor reading)"
            )
        else:
            self._put("wrench", ns, wrench)

    def _ready_to_publish(self) -> bool:
        """Commanding, and the simulator and everyone who records the telemetry are matched
        (checked once per activation)."""
        if self._command_pub is None:
            return False
        if not self._matched:
            wanted = self.values["wait_for_subscribers"]
            self._matched = self._command_pub.get_subscription_count() >= 1 and all(
                p.get_subscription_count() >= wanted for p in self._telemetry.values()
            )
        return self._matched

    def _count(self, name: str) -> None:
        self.counts[name] += 1

    def _health(self) -> Health:
        """For /diagnostics: the counters; ERROR while the states are non-finite (the plant
        diverged), WARN while no joint state comes."""
        warnings = []
        errors = []
        if self._nonfinite_state:
            errors.append("the joint states are non-finite: has the plant diverged?")
        if self._conflicted():
            errors.append(
                "two sources of states (different samples of one stamp): no state is answered "
                f"until none has come for {self.values['input_timeout']:g} s"
            )
        if self._state_publishers:
            warnings.append(
                f"{len(self._state_publishers)} publishers of {topics.JOINT_STATES.name}: "
                f"{', '.join(self._state_publishers)}"
            )
        if self._command_pub is None:
            warnings.append("inactive: the inputs are taken, no command is published")
        if not self._last_state_wall:
            warnings.append("waiting for the first joint state")
        elif self._silence_reported:
            warnings.append(f"no joint state for {self.values['input_timeout']:g} s or more")
        latest = self.sync.latest.get("joints")
        return Health(
            counters=self.counts,
            values={
                "sync": self.values["sync"],
                "force_feedback": self.controller.settings.force_feedback,
                "task_frame": self.controller.settings.task_frame,
                "last_state_stamp": None if latest is None else latest[0] * 1e-9,
                "plan_duration": self.plan.duration,
            },
            error="; ".join(errors) or None,
            warnings=warnings,
        )

    def _watch_inputs(self) -> None:
        """Say when the joint states stop (a simulator or driver that died), once per outage;
        follow a plant whose stamps jumped ahead; see who publishes the joint states."""
        now = time.monotonic()
        if self._last_state_wall and now - self._watched_at > 2.0:
            # this process did not run meanwhile (SIGSTOP): that was nobody's silence
            self._last_state_wall += now - self._watched_at
        self._watched_at = now
        self._watch_sources()
        silent = now - self._last_state_wall
        if self._last_state_wall and silent > self.values["input_timeout"]:
            if self._jumped:
                self._jumped = False
                self.sync.resync()
                self.get_logger().warning(
                    f"only states beyond max_stamp_jump for {silent:.1f} s: following them "
                    "(the plant ran on without this controller)"
                )
            if not self._silence_reported:
                self.get_logger().warning(
                    f"no joint state for {silent:.1f} s: is the simulator (or the robot driver) "
                    "running?"
                )
                self._silence_reported = True
        else:
            self._silence_reported = False

    def _watch_sources(self) -> None:
        """More than one publisher of the joint states is said (a stray one is harmless: its
        samples are checked like any; a second plant's conflict with the first's)."""
        infos = self.get_publishers_info_by_topic(
            self.resolve_topic_name(topics.JOINT_STATES.relative)
        )
        names = sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)
        if len(names) > 1 and names != self._state_publishers:
            self.get_logger().warning(
                f"{len(names)} publishers of {topics.JOINT_STATES.name}: {', '.join(names)}"
            )
        self._state_publishers = names if len(names) > 1 else []

    def _conflicted(self) -> bool:
        return time.monotonic() - self._conflict_at < self.values["input_timeout"]

    def _try_answer(self) -> None:
        if not self._ready_to_publish() or self._conflicted():
            return
        # only 'latest' judges the inputs by the clock (exact pairs them by their stamps)
        now_ns = self.get_clock().now().nanoseconds if self.latest_mode else 0
        t_ns, lagging = self.sync.ready(self.controller.settings.force_feedback, now_ns)
        if lagging:
            self._count("stale_inputs")
            self._warn(
                f"inputs stale at t = {self.sync.latest['joints'][0] * 1e-9:.3f} s "
                f"(stamps {[s * 1e-9 for s in lagging]}): no command"
            )
        if t_ns is None:
            return
        if self.sync.repeat and self._last_command is not None:
            # the same state again (a re-offer after a pause or a reset): the same answer
            self._command_pub.publish(self._last_command)
            self.sync.answered(t_ns)
            return
        joints = self.sync.message("joints")
        state = conv.robot_state(joints.positions, joints.velocities, *self.sync.message("base"))
        tau_held, plausible = self.session.held_torque(joints.efforts)
        if not plausible:
            self._warn(
                f"JointState.effort {joints.efforts.tolist()} at t = {t_ns * 1e-9:.3f} s is not "
                "a plausible torque (non-finite or beyond twice the URDF limits): using the "
                "last command instead"
            )
        self._answer(t_ns, state, tau_held)

    def _log_event(self, level: str, message: str) -> None:
        getattr(self.get_logger(), level)(message)

    def _on_tare(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.session.request_tare(TARE_SAMPLES)
        response.success = True
        response.message = (
            f"taring from the next {TARE_SAMPLES} wrist readings: nothing may touch the sensor"
        )
        return response

    def _answer(self, t_ns: int, state: RobotState, tau_held: np.ndarray) -> None:
        reading = self.sync.message("wrench") if self.controller.settings.force_feedback else None
        try:
            answer = self.session.step(t_ns, state, reading, tau_held)
        except ValueError as error:  # the controller's state is unchanged: later inputs work
            self.sync.refused(t_ns)  # tried again if the state is offered again
            self._count("failed_steps")
            self._warn(f"no command for t = {self.session.plan_time(t_ns):.3f} s: {error}")
            return
        self._publish_command(t_ns, answer.tau)
        out = answer.out
        if out is None:  # the pre-contact phase
            return
        if out.saturated:
            self._count("saturated_commands")
            self._warn(
                "torque saturated at the URDF effort limits "
                f"({self.controller.saturation_count} so far)"
            )
        if out.law.damped:
            self._count("damped_steps")
            self._warn(f"near a singularity at t = {answer.t:.3f} s: damped least squares")
        if self.session.telemetry_due(t_ns):
            self._publish_telemetry(t_ns, answer.t, out, answer.reference)
        estimator = self.controller.estimator
        if estimator is not None and estimator.updates != self._estimate_updates:
            self._estimate_updates = estimator.updates
            self._estimate_pub.publish(
                conv.inertia_stamped_message(t_ns, self.ee_frame, estimator.inertia)
            )
            self._covariance_pub.publish(conv.covariance_message(t_ns, estimator.covariance))

    def _publish_command(self, t_ns: int, tau: np.ndarray) -> None:
        self._last_command = self._command_template.serialize(t_ns, data=tau)
        self._command_pub.publish(self._last_command)
        self.sync.answered(t_ns)
        self._count("commands")

    def _publish_telemetry(
        self, t_ns: int, t: float, out: ControlStep, reference: TaskReference
    ) -> None:
        pubs, pose, twist = self._telemetry, self._task_pose, self._task_twist
        pubs[topics.POSE.name].publish(pose.serialize(t_ns, pose=pin.SE3ToXYZQUAT(out.law.pose)))
        pubs[topics.POSE_DESIRED.name].publish(
            pose.serialize(t_ns, pose=pin.SE3ToXYZQUAT(reference.pose))
        )
        pubs[topics.TWIST.name].publish(twist.serialize(t_ns, twist=out.law.twist))
        pubs[topics.TWIST_DESIRED.name].publish(twist.serialize(t_ns, twist=reference.twist))
        pubs[topics.WRENCH_USED.name].publish(
            self._world_wrench.serialize(t_ns, wrench=out.F_used)
        )
        if len(self.nominal.time) == 0:  # it failed at its first sample
            return
        t = min(t, self.nominal.time[-1])
        pubs[topics.NOMINAL_WRENCH.name].publish(
            self._ee_wrench.serialize(t_ns, wrench=self.nominal.wrench_at(t))
        )
        k = int(round(t / NOMINAL_DT))
        base = pin.XYZQUATToSE3(  # through SE3 as before: the same quaternion to the bit
            np.concatenate([self.nominal.base_position[k], self.nominal.base_orientation[k]])
        )
        pubs[topics.BASE_POSE_NOMINAL.name].publish(
            self._world_pose.serialize(t_ns, pose=pin.SE3ToXYZQUAT(base))
        )


class ImpedanceControllerNode(ImpedanceControllerBase, Node):
    """The controller node, configured and commanding from its construction (the default).
    ``**kwargs`` go to ``rclpy.node.Node``."""

    def __init__(self, **kwargs) -> None:
        Node.__init__(self, self.NODE_NAME, **kwargs)
        self._declare()
        self._configure()
        self._start_commanding()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(ImpedanceControllerNode, args))


if __name__ == "__main__":
    main()
