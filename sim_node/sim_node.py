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
state 0, published once a command publisher exists and ``wait_for_subscribers`` readers are
matched (so a recorder sees state 0), and again to each reader that matches later (so a
controller may start later).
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
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from space_robot_impedance.ros import conversions as conv
from space_robot_impedance.ros.node_main import run_node
from space_robot_impedance.ros.params import declare_and_read
from space_robot_impedance.ros.qos import STATE_QOS, publisher

from .config import SIM_PARAMETERS, SimConfig

COMMAND_TOPIC = "/effort_controller/commands"
COUNTERS = ("timeouts", "rejected_commands", "saturated_commands", "stale_commands")


class FreeFloatingSimNode(Node):
    """The plant node. ``**kwargs`` go to ``rclpy.node.Node`` (e.g. parameter_overrides)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("free_floating_sim", **kwargs)
        self.config = SimConfig.from_params(declare_and_read(self, SIM_PARAMETERS))
        self._configure(self.config)
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._state_pub = publisher(self, JointState, "/joint_states")
        self._wrench_pub = publisher(self, WrenchStamped, "/ft_sensor/wrench")
        self._base_pub = publisher(self, Odometry, "/base/odom")
        self._target_pub = publisher(self, Odometry, "/target/odom")
        self._clock_pub = publisher(self, Clock, "/clock")
        self._status_pub = publisher(self, String, "~/status")
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC,
                                 self._on_command, STATE_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/pause", lambda req, res: self._set_paused(True, res))
        self.create_service(Trigger, "~/resume", lambda req, res: self._set_paused(False, res))
        self.paused = False
        self._reset(offer=False)  # state 0 is offered once a controller is there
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

    def _configure(self, config: SimConfig) -> None:
        p = config.values
        self.robot, self.target, self.sensor = config.robot, config.target, config.sensor
        self.substeps, self.control_period_ns = config.substeps, config.control_period_ns
        self.mode, self.command_timeout = p["mode"], p["command_timeout"]
        self.max_sim_ns = int(round(p["max_sim_time"] * 1e9))
        self.world_frame, self.ee_frame = p["world_frame"], p["ee_frame"]
        self.urdf = p["urdf_path"] or "config/chaser.urdf"
        self.plant = config.make_plant()
        self.initial_state = config.initial_state()

    # --- stepping -----------------------------------------------------------------

    def _reset(self, offer: bool = True) -> None:
        self.plant.set_state(self.initial_state)
        self.sensor.reset()
        self.step_index = 0
        self.held_tau = np.zeros(self.robot.n_joints)
        self.latest_tau = np.zeros(self.robot.n_joints)
        self.first_command_seen = False
        self.diverged = False
        self._offered, self._offered_to = offer, self._state_pub.get_subscription_count() if offer else 0
        self._deadline = time.monotonic()
        if offer:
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
        cause = "the state became non-finite"
        try:
            for _ in range(self.substeps):
                self.plant.step(tau)
        except (np.linalg.LinAlgError, ArithmeticError, RuntimeError, ValueError) as error:
            cause = f"the integrator failed ({type(error).__name__}: {error})"
            self.plant.v[:] = np.nan
        self.held_tau = tau
        self.step_index += 1
        if not self.plant.is_finite():
            self.diverged = True
            self.get_logger().error(f"non-finite state at t = {self.sim_ns * 1e-9:.3f} s: {cause} under "
                                    f"torque {tau.tolist()}; stepping stopped, call ~/reset")
            self._publish_status()
            return
        self._publish_state()
        if self.finished:
            self.get_logger().info(f"reached max_sim_time at step {self.step_index}")
            self._publish_status()

    def _count(self, name: str) -> int:
        self.counters[name] += 1
        return self.counters[name]

    def _validated(self, tau: np.ndarray) -> np.ndarray:
        """The torque to apply for a received command (DESIGN §7)."""
        n = self.robot.n_joints
        if tau.shape != (n,) or not np.all(np.isfinite(tau)):
            count = self._count("rejected_commands")
            why = f"{tau.size} values for {n} joints" if tau.shape != (n,) else "NaN or inf"
            self.get_logger().warning(f"command rejected ({why}; {count} so far): holding the last "
                                      "valid torque", throttle_duration_sec=1.0)
            return self.latest_tau
        limit = self.robot.effort_limit
        if np.any(np.abs(tau) > limit):
            count = self._count("saturated_commands")
            self.get_logger().warning(f"command beyond the URDF effort limits saturated ({count} so far)",
                                      throttle_duration_sec=1.0)
            tau = np.clip(tau, -limit, limit)
        self.latest_tau = tau
        return tau

    def _on_command(self, msg: Float64MultiArray) -> None:
        tau, answers_ns = conv.parse_command(msg)
        if answers_ns is not None and answers_ns != self.sim_ns:
            self._count("stale_commands")
            return
        tau = self._validated(tau)
        self.first_command_seen = True
        if self.mode == "lockstep" and self._can_step():
            self._advance(tau)
            self._deadline = time.monotonic() + self.command_timeout

    def _watchdog(self) -> None:
        if not self._can_step():
            return
        if not self.first_command_seen:
            # offer state 0 once a controller and the awaited readers are matched, and again
            # only to readers that match later (reliable delivery covers the others)
            readers = self._state_pub.get_subscription_count()
            if (self._offered and readers > self._offered_to) or (not self._offered and self._subscribers_ready()):
                self._offered, self._offered_to = True, readers
                self._publish_state()
            return
        if time.monotonic() < self._deadline:
            return
        count = self._count("timeouts")
        self.get_logger().warning(f"no command for t = {self.sim_ns * 1e-9:.3f} s within "
                                  f"{self.command_timeout:g} s ({count} so far): zero torque",
                                  throttle_duration_sec=1.0)
        self._advance(np.zeros(self.robot.n_joints))
        self._deadline = time.monotonic() + self.command_timeout

    def _subscribers_ready(self) -> bool:
        """A controller is there, and everyone who waits for state 0 is matched."""
        wanted = self.config.values["wait_for_subscribers"]
        others = (self._wrench_pub, self._base_pub, self._target_pub, self._clock_pub)
        return (self.count_publishers(COMMAND_TOPIC) > 0 and self._state_pub.get_subscription_count() >= wanted
                and all(pub.get_subscription_count() >= wanted - 1 for pub in others))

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
                "waiting_for_first_command": not self.first_command_seen, **self.counters}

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
