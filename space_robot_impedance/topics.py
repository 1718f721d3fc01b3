"""Every name on the ROS graph, in one place (ROS-free): node names, topics with their
message types, and the QoS they are offered with.

Both nodes, the recorder, the bag analysis, the runner, the benchmarks and the tests take
their names from here. Message types are written as rosbag2 type names
(``package/msg/Type``), so that this module imports no message package; the ROS side
(:mod:`space_robot_impedance.ros.qos`) turns them into classes and profiles.
"""

from __future__ import annotations

from dataclasses import dataclass

SIM_NODE = "free_floating_sim"
CONTROLLER_NODE = "impedance_controller"
RECORDER_NODE = "bag_recorder"
RUNNER_NODE = "run_scenarios"
#: the executable of the simulator and the controller (and a recorder) in one process
COMPOSED_EXECUTABLE = "composed"

#: Depth of the reliable queues of every package topic: 10 s of a 1 kHz topic, so that a
#: recorder that stalls for seconds (a loaded machine, a disk that blocks its writes) loses
#: nothing (a depth of 1000 loses messages in such a stall). Memory is taken only by the messages
#: a reader has not taken yet.
QUEUE_DEPTH = 10000


@dataclass(frozen=True)
class Topic:
    """A topic of the package: its default name and rosbag2 message type name."""

    name: str
    type: str

    @property
    def relative(self) -> str:
        """The name the nodes use: relative, so that a namespace (``__ns``) or a remap moves
        it (several robots on one graph); ``/clock`` stays global (ROS time has one source),
        and ``/diagnostics`` (the aggregator's one input; each status names its node)."""
        return self.name if self.name in ("/clock", "/diagnostics") else self.name.lstrip("/")


CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock")
JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState")
WRIST_WRENCH = Topic("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped")
BASE_ODOM = Topic("/base/odom", "nav_msgs/msg/Odometry")
TARGET_ODOM = Topic("/target/odom", "nav_msgs/msg/Odometry")
COMMANDS = Topic("/effort_controller/commands", "std_msgs/msg/Float64MultiArray")
SIM_STATUS = Topic(f"/{SIM_NODE}/status", "std_msgs/msg/String")
#: The plant's exact joint state, beside the encoders' on JOINT_STATES, when the sensor model
#: has errors: what a run is judged by (a real robot has no such topic).
TRUE_JOINT_STATES = Topic(f"/{SIM_NODE}/ground_truth/joint_states", "sensor_msgs/msg/JointState")
#: The base's exact odometry beside the navigation's on BASE_ODOM, on the same grid as
#: TRUE_JOINT_STATES, when the sensor model has errors.
TRUE_BASE_ODOM = Topic(f"/{SIM_NODE}/ground_truth/base/odom", "nav_msgs/msg/Odometry")
#: The URDF the simulator simulates, with the grasped target as a link (transient local:
#: robot_state_publisher, RViz and Foxglove get it whenever they join).
ROBOT_DESCRIPTION = Topic("/robot_description", "std_msgs/msg/String")
#: world -> base_link at ``markers_rate`` where tf2_msgs is importable (robot_state_publisher
#: does the arm, and the target: it is a link of /robot_description, fixed to the ee).
TF = Topic("/tf", "tf2_msgs/msg/TFMessage")
#: The base, arm and target as shapes in ``world`` at ``markers_rate`` of sim time.
MARKERS = Topic(f"/{SIM_NODE}/markers", "visualization_msgs/msg/MarkerArray")
#: Each node's health once a second (ros/diagnostics.py).
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
POSE = Topic("/impedance/pose", "geometry_msgs/msg/PoseStamped")
POSE_DESIRED = Topic("/impedance/pose_desired", "geometry_msgs/msg/PoseStamped")
TWIST = Topic("/impedance/twist", "geometry_msgs/msg/TwistStamped")
TWIST_DESIRED = Topic("/impedance/twist_desired", "geometry_msgs/msg/TwistStamped")
WRENCH_USED = Topic("/impedance/wrench_used", "geometry_msgs/msg/WrenchStamped")
NOMINAL_WRENCH = Topic("/impedance/nominal_wrench", "geometry_msgs/msg/WrenchStamped")
BASE_POSE_NOMINAL = Topic("/impedance/base_pose_nominal", "geometry_msgs/msg/PoseStamped")
#: The identified grasped body (frame ``ee``; inertia about its centre of mass), on every
#: update of the estimate and at the contact (the prior).
ESTIMATED_INERTIA = Topic("/impedance/estimated_inertia", "geometry_msgs/msg/InertiaStamped")
#: Its 10 x 10 covariance, row-major, of Pinocchio's dynamic parameters about the ee origin
#: (m, m c, Ixx, Ixy, Iyy, Ixz, Iyz, Izz); the first layout label is ``stamp_ns=<stamp>``.
ESTIMATED_INERTIA_COVARIANCE = Topic(
    "/impedance/estimated_inertia_covariance", "std_msgs/msg/Float64MultiArray"
)

#: The counters in the simulator's status (JSON on SIM_STATUS), what each one counts.
SIM_COUNTERS = (
    "timeouts",  # zero-torque periods: no controller was matched (lock-step)
    "late_answers",  # lock-step answers still awaited after command_timeout (warned, re-offered)
    "foreign_commands",  # lock-step: commands without a well-formed tag (never a step)
    "rejected_commands",  # wrong length or non-finite: the last valid torque held
    "saturated_commands",  # beyond the URDF effort limits: clipped
    "stale_commands",  # tagged with another state's stamp (lock-step) or too old (free-running)
    "duplicate_answers",  # a second answer to a state already answered: two controllers?
    "unanswered_steps",  # free-running steps with no command fresh enough: zero torque
    "repeated_states",  # a state published again (state 0 unanswered, a late reader, a resume)
)
#: Counters of what a recording holds, not of the run (the same run, a stamp twice): no run
#: event, no WARN on /diagnostics.
RECORDING_COUNTERS = ("repeated_states",)

#: The controller's counters on /diagnostics, what each one counts.
CONTROLLER_COUNTERS = (
    "commands",  # torque commands published
    "stale_inputs",  # answers withheld: an input beyond its age bound (or its stamp's lag)
    "dropped_inputs",  # non-finite, incomplete, in another frame or beyond wrench_limit
    "saturated_commands",  # torques clipped at the URDF effort limits
    "damped_steps",  # near a singularity: damped least squares
    "failed_steps",  # the law refused the state: no command for it
)

#: The plant's limit counters in the status: plant steps begun with a joint on an end stop,
#: or beyond its velocity limit (core.plant.JointLimits).
PLANT_COUNTERS = ("stop_contacts", "speed_limit_events")

#: What the simulator publishes every control period.
SIM_STATE_TOPICS = (CLOCK, JOINT_STATES, WRIST_WRENCH, BASE_ODOM, TARGET_ODOM)
#: The controller's telemetry, every ``telemetry_period`` of simulation time.
TELEMETRY_TOPICS = (
    POSE,
    POSE_DESIRED,
    TWIST,
    TWIST_DESIRED,
    WRENCH_USED,
    NOMINAL_WRENCH,
    BASE_POSE_NOMINAL,
)
#: Everything the package publishes; what the recorder records by default.
PACKAGE_TOPICS = (
    *SIM_STATE_TOPICS,
    TRUE_JOINT_STATES,
    TRUE_BASE_ODOM,
    MARKERS,
    COMMANDS,
    SIM_STATUS,
    *TELEMETRY_TOPICS,
    ESTIMATED_INERTIA,
    ESTIMATED_INERTIA_COVARIANCE,
)


#: What the recorder records by default: the package's topics, and the description, which it
#: subscribes once its publisher is there, with that publisher's (transient local) QoS.
RECORDED_TOPICS = (*PACKAGE_TOPICS, ROBOT_DESCRIPTION)


def topic_type(name: str) -> str | None:
    """The message type of a package topic, or None for a foreign one."""
    return next((topic.type for topic in PACKAGE_TOPICS if topic.name == name), None)
