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

Inputs are checked: nothing is commanded before the first complete state; a non-finite
value, a joint state with missing fields, or a wrench in another frame than ``ee_frame``
is dropped and warned (throttled); inputs whose stamps lag the joint state by more than
``state_timeout`` are stale. A state stamp that goes back in time (the simulator was
reset) restarts the plan and the inertia estimate.
"""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from .parameters import ParameterError
from .planner import predict_nominal
from .ros import conversions as conv
from .ros.node_main import run_node
from .ros.params import declare_and_read, live_update_validator
from .ros.qos import STATE_QOS, publisher
from .scenario import CONTROLLER_PARAMETERS, ControllerConfig, settings_from_params

NOMINAL_HORIZON = 60.0  # s of planner prediction (the paper's figures); held constant after
NOMINAL_DT = 0.02


class ImpedanceControllerNode(Node):
    """The controller node. ``**kwargs`` go to ``rclpy.node.Node``."""

    def __init__(self, **kwargs) -> None:
        super().__init__("impedance_controller", **kwargs)
        self.values = declare_and_read(self, CONTROLLER_PARAMETERS)
        self.config = ControllerConfig.from_params(self.values)
        self.robot = self.config.robot
        self.controller = self.config.make_controller()
        self.plan = self.config.make_plan()
        self.nominal = predict_nominal(self.robot, self.config.estimated_target, self.config.grasp,
                                       self.plan, NOMINAL_HORIZON, NOMINAL_DT)
        self.ee_frame = self.values["ee_frame"]
        self.task_frame_id = self.robot.base_link if self.config.settings.task_frame == "base" else "world"
        self.stale_ns = int(self.values["state_timeout"] * 1e9)
        self.telemetry_ns = int(round(self.values["telemetry_period"] * 1e9))
        self._joints: JointState | None = None
        self._base: Odometry | None = None
        self._wrench: WrenchStamped | None = None
        self._answered_ns: int | None = None
        self._tau_prev = np.zeros(self.robot.n_joints)
        self.create_subscription(JointState, "/joint_states", self._on_joints, STATE_QOS)
        self.create_subscription(Odometry, "/base/odom", self._on_base, STATE_QOS)
        self.create_subscription(WrenchStamped, "/ft_sensor/wrench", self._on_wrench, STATE_QOS)
        self._pose_pub = publisher(self, PoseStamped, "/impedance/pose")
        self._pose_d_pub = publisher(self, PoseStamped, "/impedance/pose_desired")
        self._twist_pub = publisher(self, TwistStamped, "/impedance/twist")
        self._twist_d_pub = publisher(self, TwistStamped, "/impedance/twist_desired")
        self._wrench_used_pub = publisher(self, WrenchStamped, "/impedance/wrench_used")
        self._nominal_wrench_pub = publisher(self, WrenchStamped, "/impedance/nominal_wrench")
        self._nominal_base_pub = publisher(self, PoseStamped, "/impedance/base_pose_nominal")
        # the command publisher last: the simulator offers its first state once it sees it
        self._command_pub = publisher(self, Float64MultiArray, "/effort_controller/commands")
        self._telemetry_pubs = (self._pose_pub, self._pose_d_pub, self._twist_pub, self._twist_d_pub,
                                self._wrench_used_pub, self._nominal_wrench_pub, self._nominal_base_pub)
        self._matched = False
        self.create_timer(0.01, self._try_answer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(live_update_validator(
            CONTROLLER_PARAMETERS, cross_check=self._check_settings, current=lambda: self.values))
        self.add_post_set_parameters_callback(self._apply_parameters)
        s = self.config.settings
        self.get_logger().info(
            f"task frame {s.task_frame}, force feedback {s.force_feedback}, wrench prediction "
            f"{s.wrench_prediction}, null-space damping {s.nullspace_damping:g}, Lambda_d "
            f"{s.gains.Lambda_d.tolist()}, D_d {s.gains.D_d.tolist()}, K_d {s.gains.K_d.tolist()}, "
            f"plan {self.plan.duration:g} s, estimated target {self.config.estimated_target.mass:g} kg")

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
            self.values[parameter.name] = list(value) if not isinstance(value, (bool, int, float, str)) else value
        self.controller.settings = settings_from_params(self.values)
        self.get_logger().info("parameters set: " + ", ".join(f"{p.name} = {self.values[p.name]}"
                                                               for p in parameters))

    # --- inputs -------------------------------------------------------------------

    def _warn(self, text: str) -> None:
        self.get_logger().warning(text, throttle_duration_sec=1.0)

    def _on_joints(self, msg: JointState) -> None:
        self._joints = msg
        self._try_answer()

    def _on_base(self, msg: Odometry) -> None:
        self._base = msg
        self._try_answer()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        if msg.header.frame_id != self.ee_frame:
            self._warn(f"wrench in frame '{msg.header.frame_id}' rejected: the sensor frame is '{self.ee_frame}'")
            return
        if not np.all(np.isfinite(conv.wrench_from_message(msg.wrench))):
            self._warn("non-finite wrench dropped")
            return
        self._wrench = msg
        self._try_answer()

    def _ready_to_publish(self) -> bool:
        """The simulator and everyone who records the telemetry are matched (checked once)."""
        if not self._matched:
            wanted = self.values["wait_for_subscribers"]
            self._matched = (self._command_pub.get_subscription_count() >= 1
                             and all(p.get_subscription_count() >= wanted for p in self._telemetry_pubs))
        return self._matched

    def _try_answer(self) -> None:
        if self._joints is None or self._base is None or not self._ready_to_publish():
            return
        t_ns = conv.nanoseconds(self._joints.header.stamp)
        if self._answered_ns is not None and t_ns == self._answered_ns:
            return
        needs_wrench = self.controller.settings.force_feedback
        stamps = [conv.nanoseconds(self._base.header.stamp)]
        if needs_wrench:
            if self._wrench is None:
                return
            stamps.append(conv.nanoseconds(self._wrench.header.stamp))
        if any(stamp != t_ns for stamp in stamps):
            if any(t_ns - stamp > self.stale_ns for stamp in stamps):
                self._warn(f"inputs stale at t = {t_ns * 1e-9:.3f} s (stamps {[s * 1e-9 for s in stamps]})")
            return  # the matching messages of this stamp are still on their way
        try:
            state = conv.robot_state_from_messages(self._joints, self._base, self.robot.joint_names)
        except ValueError as error:
            self._warn(f"state dropped: {error}")
            return
        if not state.is_finite():
            self._warn(f"non-finite state at t = {t_ns * 1e-9:.3f} s dropped")
            return
        if self._answered_ns is not None and t_ns < self._answered_ns:
            self.get_logger().info("state stamp went back in time: plan and estimate restart")
            self.controller.reset()
        self._answer(t_ns, state)

    def _answer(self, t_ns: int, state) -> None:
        t = t_ns * 1e-9
        reference = self.plan.reference(t)
        wrench_world = None
        if self.controller.settings.force_feedback:
            R = self.robot.ee_placement(state).rotation
            w_ee = conv.wrench_from_message(self._wrench.wrench)
            wrench_world = np.concatenate([R @ w_ee[:3], R @ w_ee[3:]])
        efforts = np.asarray(self._joints.effort, dtype=float)
        tau_prev = efforts if efforts.shape == (self.robot.n_joints,) else self._tau_prev
        out = self.controller.step(state, reference, wrench_world, tau_prev)
        if not np.all(np.isfinite(out.tau)):
            self._warn(f"non-finite torque at t = {t:.3f} s not sent")
            return
        self._command_pub.publish(conv.command_message(out.tau, t_ns))
        self._answered_ns, self._tau_prev = t_ns, out.tau
        if out.saturated:
            self._warn(f"torque saturated at the URDF effort limits ({self.controller.saturation_count} so far)")
        if out.law.damped:
            self._warn(f"near a singularity at t = {t:.3f} s: damped least squares")
        if self.telemetry_ns == 0 or t_ns % self.telemetry_ns == 0:
            self._publish_telemetry(t_ns, out, reference)

    def _publish_telemetry(self, t_ns: int, out, reference) -> None:
        stamp = conv.stamp(t_ns)
        for pub, pose in ((self._pose_pub, out.law.pose), (self._pose_d_pub, reference.pose)):
            msg = PoseStamped()
            msg.header.stamp, msg.header.frame_id = stamp, self.task_frame_id
            msg.pose = conv.pose_message(pose)
            pub.publish(msg)
        for pub, twist in ((self._twist_pub, out.law.twist), (self._twist_d_pub, reference.twist)):
            msg = TwistStamped()
            msg.header.stamp, msg.header.frame_id = stamp, self.task_frame_id
            msg.twist = conv.twist_message(twist)
            pub.publish(msg)
        used = WrenchStamped()
        used.header.stamp, used.header.frame_id = stamp, "world"
        used.wrench = conv.wrench_message(out.F_used)
        self._wrench_used_pub.publish(used)
        t = min(t_ns * 1e-9, self.nominal.time[-1])
        nominal = WrenchStamped()
        nominal.header.stamp, nominal.header.frame_id = stamp, self.ee_frame
        nominal.wrench = conv.wrench_message(self.nominal.wrench_at(t))
        self._nominal_wrench_pub.publish(nominal)
        base = PoseStamped()
        base.header.stamp, base.header.frame_id = stamp, "world"
        k = int(round(t / NOMINAL_DT))
        base.pose = conv.pose_message(pin.XYZQUATToSE3(np.concatenate(
            [self.nominal.base_position[k], self.nominal.base_orientation[k]])))
        self._nominal_base_pub.publish(base)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(ImpedanceControllerNode, args))


if __name__ == "__main__":
    main()
