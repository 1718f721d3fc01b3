"""``free_floating_sim``: the plant as a ROS 2 node (a thin adapter over sim_node.plant).

Publishes, every control period, in simulation time:

* ``/clock`` (rosgraph_msgs/Clock)
* ``/joint_states`` (sensor_msgs/JointState): URDF joint names in chain order; ``effort``
  is the torque held during the step that ended at this state, i.e. the torque under
  which the wrist wrench below is measured.
* ``/ft_sensor/wrench`` (geometry_msgs/WrenchStamped): the wrench the target exerts on
  the end-effector at this state under the held torque (a causal wrist sensor), frame
  ``ee``, about its origin.
* ``/base/odom``, ``/target/odom`` (nav_msgs/Odometry): ``world`` -> ``base_link`` /
  ``target`` (the target's centre of mass, principal axes); twist in the child frame.
* ``~/status`` (std_msgs/String, JSON): step, sim time, counters; on change and at 1 Hz.

Subscribes ``/effort_controller/commands`` (std_msgs/Float64MultiArray, torques in
``/joint_states`` order). Services (std_srvs/Trigger): ``~/reset``, ``~/pause``, ``~/resume``.

Lock-step (default): after publishing state k the sim waits for the command that answers
it, then integrates one control period and publishes state k+1. A command tagged with
the stamp of an older state is dropped (counted ``stale_commands``); an untagged command
answers the state being waited on. Until the first command ever arrives the sim holds
state 0 and re-publishes it every ``command_timeout`` (so a controller may start later).
After that, no answer within ``command_timeout`` (wall clock) means one period with zero
torque (counted ``timeouts``, warned). A rejected command (wrong length, NaN/inf) answers
its step with the last valid torque held (counted ``rejected_commands``); torques beyond
the URDF effort limits are saturated (counted ``saturated_commands``).

Free-running: a wall-clock timer steps at the control period with the latest valid
command held (zero-order hold).

A non-finite state stops the stepping (``diverged``), logged once; the services stay up.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import pinocchio as pin
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from space_robot_impedance.resources import config_path, default_urdf
from space_robot_impedance.ros import conversions as conv
from space_robot_impedance.ros.node_main import run_node
from space_robot_impedance.ros.params import (Counter, ParameterError, ParamSpec, declare_and_read,
                                              each, finite, length, non_negative, nonzero_vector,
                                              one_of, positive)

from .plant import (FreeFloatingPlant, FreeFloatingRobot, GraspConditions, SensorModel,
                    TargetParams, contact_state)

STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

PARAMETERS = (
    ParamSpec("urdf_path", "", "URDF of the chaser; '' = the package's config/chaser.urdf; "
              "a relative name is looked up in the package's config/"),
    ParamSpec("ee_frame", "ee", "end-effector frame of the URDF (the wrist sensor frame)"),
    ParamSpec("world_frame", "world", "inertial frame id of the odometry"),
    ParamSpec("mode", "lockstep", "'lockstep' (wait for each command) or 'free_running' "
              "(real-time pace, zero-order hold)", (one_of("lockstep", "free_running"),)),
    ParamSpec("physics_dt", 0.001, "RK4 integration step [s]", (finite, positive)),
    ParamSpec("control_period", 0.001, "period of published states and commands [s]; a "
              "multiple of physics_dt", (finite, positive)),
    ParamSpec("command_timeout", 0.5, "lock-step: wall-clock wait for a command before a "
              "zero-torque period [s]", (finite, positive)),
    ParamSpec("max_sim_time", 0.0, "stop stepping at this simulation time [s]; 0 = never",
              (finite, non_negative)),
    ParamSpec("target.mass", 140.0, "true mass of the grasped target [kg] (Table I)", (finite, positive)),
    ParamSpec("target.inertia", [18.0, 20.0, 22.0], "true principal inertia [kg m^2] (Table I)",
              (length(3), finite, each(lambda x: x > 0, "must be > 0"))),
    ParamSpec("target.grasp_offset", [0.0, 0.0, 0.5], "target centre of mass in the ee frame [m]",
              (length(3), finite)),
    ParamSpec("target.grasp_orientation", [0.0, 0.0, 0.0, 1.0], "principal axes in the ee "
              "frame, quaternion (x, y, z, w)", (length(4), finite, nonzero_vector)),
    ParamSpec("initial.base_position", [0.0, 0.0, 0.0], "base origin at contact [m]", (length(3), finite)),
    ParamSpec("initial.base_orientation", [0.0, 0.0, 0.0, 1.0], "base quaternion (x, y, z, w) at contact",
              (length(4), finite, nonzero_vector)),
    ParamSpec("initial.joint_positions", [0.2, 0.5, 0.3, 1.5, -0.3, -0.5, 0.1],
              "joint angles at contact [rad]", (finite,)),
    ParamSpec("initial.tumble_rate", 0.05, "target angular speed the planner expects [rad/s]", (finite,)),
    ParamSpec("initial.tumble_axis", [0.0, 0.0, 1.0], "tumble axis in world",
              (length(3), finite, nonzero_vector)),
    ParamSpec("initial.tumble_rate_error", 0.0, "actual minus expected tumble rate [rad/s] "
              "(0.05 for the impact case, Fig. 7)", (finite,)),
    ParamSpec("sensor.force_noise_std", 0.0, "wrist force noise [N]", (finite, non_negative)),
    ParamSpec("sensor.torque_noise_std", 0.0, "wrist torque noise [N m]", (finite, non_negative)),
    ParamSpec("sensor.wrench_bias", [0.0] * 6, "wrist wrench bias, ee frame [N, N m]", (length(6), finite)),
    ParamSpec("sensor.joint_position_noise_std", 0.0, "joint angle noise [rad]", (finite, non_negative)),
    ParamSpec("sensor.joint_velocity_noise_std", 0.0, "joint rate noise [rad/s]", (finite, non_negative)),
    ParamSpec("sensor.seed", 0, "seed of the sensor noise", (non_negative,)),
)


class FreeFloatingSimNode(Node):
    """The plant node. ``**kwargs`` go to ``rclpy.node.Node`` (e.g. parameter_overrides)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("free_floating_sim", **kwargs)
        p = declare_and_read(self, PARAMETERS)
        self._configure(p)
        self.counters = Counter()
        self._state_pub = self.create_publisher(JointState, "/joint_states", STATE_QOS)
        self._wrench_pub = self.create_publisher(WrenchStamped, "/ft_sensor/wrench", STATE_QOS)
        self._base_pub = self.create_publisher(Odometry, "/base/odom", STATE_QOS)
        self._target_pub = self.create_publisher(Odometry, "/target/odom", STATE_QOS)
        self._clock_pub = self.create_publisher(Clock, "/clock", STATE_QOS)
        self._status_pub = self.create_publisher(String, "~/status", STATE_QOS)
        self.create_subscription(Float64MultiArray, "/effort_controller/commands",
                                 self._on_command, STATE_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/pause", lambda req, res: self._set_paused(True, res))
        self.create_service(Trigger, "~/resume", lambda req, res: self._set_paused(False, res))
        self.paused = False
        self._reset()
        if self.mode == "lockstep":
            self.create_timer(min(0.01, self.command_timeout / 5), self._watchdog)
        else:
            self.create_timer(self.control_period_ns * 1e-9, self._free_running_tick)
        self.create_timer(1.0, self._publish_status)
        self.get_logger().info(
            f"{self.mode}, control period {self.control_period_ns * 1e-6:g} ms, "
            f"{self.substeps} RK4 step(s) per period, robot {self.robot.n_joints} joints from "
            f"{self.urdf}, target {self.target.mass:g} kg, max_sim_time {self.max_sim_ns * 1e-9:g} s")

    # --- configuration ------------------------------------------------------------

    def _configure(self, p: dict) -> None:
        self.urdf = config_path(p["urdf_path"]) if p["urdf_path"] else default_urdf()
        try:
            self.robot = FreeFloatingRobot.from_urdf(self.urdf, ee_frame=p["ee_frame"])
        except (FileNotFoundError, ValueError) as error:
            raise ParameterError(f"parameter 'urdf_path' = {p['urdf_path']!r}: {error}") from None
        n = self.robot.n_joints
        if len(p["initial.joint_positions"]) != n:
            raise ParameterError(f"parameter 'initial.joint_positions' = {p['initial.joint_positions']!r}: "
                                 f"must have {n} elements (the URDF's joints)")
        substeps = p["control_period"] / p["physics_dt"]
        if abs(substeps - round(substeps)) > 1e-9 * substeps or round(substeps) < 1:
            raise ParameterError(f"parameter 'control_period' = {p['control_period']!r}: must be a "
                                 f"whole multiple of physics_dt = {p['physics_dt']!r}")
        self.substeps = int(round(substeps))
        self.control_period_ns = int(round(p["control_period"] * 1e9))
        self.mode, self.command_timeout = p["mode"], p["command_timeout"]
        self.max_sim_ns = int(round(p["max_sim_time"] * 1e9))
        self.world_frame, self.ee_frame = p["world_frame"], p["ee_frame"]
        self.target = TargetParams(p["target.mass"], tuple(p["target.inertia"]),
                                   tuple(p["target.grasp_offset"]), tuple(p["target.grasp_orientation"]))
        self.grasp = GraspConditions(tuple(p["initial.base_position"]), tuple(p["initial.base_orientation"]),
                                     tuple(p["initial.joint_positions"]), p["initial.tumble_rate"],
                                     tuple(p["initial.tumble_axis"]), p["initial.tumble_rate_error"])
        self.sensor = SensorModel(p["sensor.force_noise_std"], p["sensor.torque_noise_std"],
                                  tuple(p["sensor.wrench_bias"]), p["sensor.joint_position_noise_std"],
                                  p["sensor.joint_velocity_noise_std"], p["sensor.seed"])
        self.plant = FreeFloatingPlant(self.robot, self.target, dt=p["physics_dt"])
        self.initial_state = contact_state(self.robot, self.target, self.grasp)

    # --- stepping -----------------------------------------------------------------

    def _reset(self) -> None:
        self.plant.set_state(self.initial_state)
        self.sensor.reset()
        self.step_index = 0
        self.held_tau = np.zeros(self.robot.n_joints)
        self.latest_tau = np.zeros(self.robot.n_joints)
        self.first_command_seen = False
        self.diverged = False
        self._publish_state()

    @property
    def sim_ns(self) -> int:
        return self.step_index * self.control_period_ns

    @property
    def finished(self) -> bool:
        return self.max_sim_ns > 0 and self.sim_ns >= self.max_sim_ns

    def _can_step(self) -> bool:
        return not (self.paused or self.diverged or self.finished)

    def _advance(self, tau: np.ndarray) -> None:
        for _ in range(self.substeps):
            self.plant.step(tau)
        self.held_tau = tau
        self.step_index += 1
        if not self.plant.is_finite():
            self.diverged = True
            self.get_logger().error(f"state became non-finite at t = {self.sim_ns * 1e-9:.3f} s "
                                    f"(torque {tau.tolist()}): stepping stopped; call ~/reset")
            self._publish_status()
            return
        self._publish_state()
        if self.finished:
            self.get_logger().info(f"reached max_sim_time at step {self.step_index}")
            self._publish_status()

    def _validated(self, tau: np.ndarray) -> np.ndarray:
        """The torque to apply for a received command (DESIGN §7)."""
        n = self.robot.n_joints
        if tau.shape != (n,) or not np.all(np.isfinite(tau)):
            count = self.counters.add("rejected_commands")
            why = f"{tau.size} values for {n} joints" if tau.shape != (n,) else "NaN or inf"
            self.get_logger().warning(f"command rejected ({why}; {count} so far): holding the last "
                                      "valid torque", throttle_duration_sec=1.0)
            return self.latest_tau
        limit = self.robot.effort_limit
        if np.any(np.abs(tau) > limit):
            count = self.counters.add("saturated_commands")
            self.get_logger().warning(f"command beyond the URDF effort limits saturated ({count} so far)",
                                      throttle_duration_sec=1.0)
            tau = np.clip(tau, -limit, limit)
        self.latest_tau = tau
        return tau

    def _on_command(self, msg: Float64MultiArray) -> None:
        tau, answers_ns = conv.parse_command(msg)
        if answers_ns is not None and answers_ns != self.sim_ns:
            self.counters.add("stale_commands")
            return
        tau = self._validated(tau)
        self.first_command_seen = True
        if self.mode == "lockstep" and self._can_step():
            self._advance(tau)
            self._deadline = time.monotonic() + self.command_timeout

    def _watchdog(self) -> None:
        if not self._can_step() or time.monotonic() < self._deadline:
            return
        if not self.first_command_seen:
            self._publish_state()  # a controller may join late: offer state 0 again
            self._deadline = time.monotonic() + self.command_timeout
            return
        count = self.counters.add("timeouts")
        self.get_logger().warning(f"no command for t = {self.sim_ns * 1e-9:.3f} s within "
                                  f"{self.command_timeout:g} s ({count} so far): zero torque",
                                  throttle_duration_sec=1.0)
        self._advance(np.zeros(self.robot.n_joints))
        self._deadline = time.monotonic() + self.command_timeout

    def _free_running_tick(self) -> None:
        if self._can_step():
            self._advance(self.latest_tau)

    # --- publishing ---------------------------------------------------------------

    def _publish_state(self) -> None:
        ns = self.sim_ns
        self._deadline = time.monotonic() + self.command_timeout
        self._clock_pub.publish(Clock(clock=conv.stamp(ns)))
        state = self.plant.state()
        positions, velocities = self.sensor.joints(state.joint_positions, state.joint_velocities)
        self._state_pub.publish(conv.joint_state_message(ns, self.robot.joint_names, positions,
                                                         velocities, self.held_tau))
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = conv.stamp(ns), self.ee_frame
        wrench.wrench = conv.wrench_message(self.sensor.wrench(
            self.plant.internal_wrench(self.held_tau, frame="ee")))
        self._wrench_pub.publish(wrench)
        base = pin.XYZQUATToSE3(np.r_[state.base_position, state.base_orientation])
        self._base_pub.publish(conv.odometry_message(ns, self.world_frame, self.robot.base_link,
                                                     base, state.base_twist))
        target_pose, target_twist = self.plant.target_pose_twist()
        self._target_pub.publish(conv.odometry_message(ns, self.world_frame, "target",
                                                       target_pose, target_twist))

    def status(self) -> dict:
        return {"step": self.step_index, "sim_time": self.sim_ns * 1e-9, "mode": self.mode,
                "paused": self.paused, "diverged": self.diverged, "finished": self.finished,
                "waiting_for_first_command": not self.first_command_seen,
                **{name: self.counters.counts.get(name, 0) for name in
                   ("timeouts", "rejected_commands", "saturated_commands", "stale_commands")}}

    def _publish_status(self) -> None:
        self._status_pub.publish(String(data=json.dumps(self.status())))

    # --- services -----------------------------------------------------------------

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset()
        self._publish_status()
        response.success, response.message = True, "reset to the contact state, t = 0"
        return response

    def _set_paused(self, paused: bool, response: Trigger.Response) -> Trigger.Response:
        self.paused = paused
        self._deadline = time.monotonic() + self.command_timeout
        if not paused and self.mode == "lockstep":
            self._publish_state()  # the answer to the pending state may have been dropped
        self._publish_status()
        response.success, response.message = True, "paused" if paused else "resumed"
        return response


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(FreeFloatingSimNode, args))


if __name__ == "__main__":
    main()
