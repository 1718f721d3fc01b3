"""Read a recorded run (rosbag2, any storage) into numpy arrays, and summarize it.

Uses ``rosbags.highlevel.AnyReader``: no ROS installation is needed to analyse a bag.
Times are the message header stamps (simulation time) where the message has one. The
per-step topics in the layout the package's nodes publish are read at their templates'
byte offsets (:mod:`space_robot_impedance.protocol.templates`), every other message is
deserialized: the same numbers, a third of the time.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
from rosbags.highlevel import AnyReader

from ... import topics
from ...core.control import pose_error
from ...core.frames import rotate6
from ...core.kinematics import relative_kinematics
from ...core.model import Compound, RobotState, TargetParams
from ...core.planner import task_pose_twist
from ...protocol import templates
from ...protocol.bags import damage, truncated
from ...protocol.stamps import STAMP_TAG, parse_command_tag
from ...protocol.stamps import stamp_ns as _ns
from ..loop.identification import identification_error
from ..loop.verdict import Verdict, VerdictBands, judge

SERIES = {
    topics.JOINT_STATES.name: "joints",
    topics.TRUE_JOINT_STATES.name: "true_joints",
    topics.BASE_ODOM.name: "base",
    topics.TRUE_BASE_ODOM.name: "true_base",
    topics.TARGET_ODOM.name: "target",
    topics.WRIST_WRENCH.name: "wrench",
    topics.COMMANDS.name: "command",
    topics.TWIST.name: "twist",
    topics.TWIST_DESIRED.name: "twist_desired",
    topics.NOMINAL_WRENCH.name: "nominal_wrench",
    topics.BASE_POSE_NOMINAL.name: "base_nominal",
    topics.WRENCH_USED.name: "wrench_used",
    topics.POSE.name: "pose",
    topics.POSE_DESIRED.name: "pose_desired",
    topics.ESTIMATED_INERTIA.name: "estimate",
    topics.ESTIMATED_INERTIA_COVARIANCE.name: "estimate_covariance",
}


def _vector3(v) -> list[float]:
    return [v.x, v.y, v.z]


def _row(kind: str, msg) -> tuple[int | None, list[float]]:
    if kind in ("joints", "true_joints"):
        return _ns(msg.header.stamp), [*msg.position, *msg.velocity, *msg.effort]
    if kind in ("base", "true_base", "target"):
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        t = msg.twist.twist
        return _ns(msg.header.stamp), [
            p.x,
            p.y,
            p.z,
            o.x,
            o.y,
            o.z,
            o.w,
            *_vector3(t.linear),
            *_vector3(t.angular),
        ]
    if kind in ("wrench", "nominal_wrench", "wrench_used"):
        return _ns(msg.header.stamp), [*_vector3(msg.wrench.force), *_vector3(msg.wrench.torque)]
    if kind in ("twist", "twist_desired"):
        return _ns(msg.header.stamp), [*_vector3(msg.twist.linear), *_vector3(msg.twist.angular)]
    if kind in ("base_nominal", "pose", "pose_desired"):
        p, o = msg.pose.position, msg.pose.orientation
        return _ns(msg.header.stamp), [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    if kind == "command":
        return parse_command_tag(d.label for d in msg.layout.dim), list(msg.data)
    if kind == "estimate":  # Pinocchio's dynamic parameters about the ee origin, as estimated
        body = msg.inertia
        about_com = np.array(
            [
                [body.ixx, body.ixy, body.ixz],
                [body.ixy, body.iyy, body.iyz],
                [body.ixz, body.iyz, body.izz],
            ]
        )
        inertia = pin.Inertia(body.m, np.array(_vector3(body.com)), about_com)
        return _ns(msg.header.stamp), list(inertia.toDynamicParameters())
    if kind == "estimate_covariance":
        return parse_command_tag((d.label for d in msg.layout.dim), STAMP_TAG), list(msg.data)
    raise ValueError(kind)


@dataclass
class RunData:
    """Time series of one run: ``time[name]`` in seconds (sim time), ``data[name]`` rows.

    Rows: joints, true_joints = (positions, velocities, efforts) of the encoders and of the
    plant (the simulator's ground truth, recorded when its sensor model has errors);
    base/target = (position, quaternion x y z w, twist in the child frame);
    wrench/nominal_wrench/wrench_used = (force, torque); twist/twist_desired = task-frame
    twist; base_nominal = (position, quaternion);
    command = torques (time = the stamp of the state it answers).
    """

    path: str
    time: dict[str, np.ndarray] = field(default_factory=dict)
    data: dict[str, np.ndarray] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    #: per series topic, the messages whose stamp an earlier one had (a state published
    #: again, the simulator's ``repeated_states``, and its answer): not new samples
    repeats: dict[str, int] = field(default_factory=dict)
    msgtypes: dict[str, str] = field(default_factory=dict)
    status: dict = field(default_factory=dict)
    #: task_errors' results as (robot, task frame, result): the table, the verdict and the
    #: figures all need them, and rebuilding them from every ground-truth state is slow
    _task_errors: list = field(default_factory=list, repr=False, compare=False)

    def has(self, name: str) -> bool:
        return name in self.data and len(self.data[name]) > 0

    @property
    def plant_joints(self) -> str:
        """The series of the plant's own joint state: the ground truth where it was
        recorded, else the encoders (exact with the ideal sensor)."""
        return "true_joints" if self.has("true_joints") else "joints"

    @property
    def plant_base(self) -> str:
        """The series of the plant's own base odometry: the ground truth where it was
        recorded, else the navigation's (exact without navigation errors)."""
        return "true_base" if self.has("true_base") else "base"

    def states(self, every: int = 1) -> list[tuple[float, RobotState]]:
        """(time, plant state) every ``every`` joint states that have a base odometry of the
        same stamp; the base twist in world axes."""
        base_by_time = {
            round(t * 1e9): row
            for t, row in zip(self.time[self.plant_base], self.data[self.plant_base], strict=True)
        }
        kind = self.plant_joints
        out = []
        for t, row in list(zip(self.time[kind], self.data[kind], strict=True))[::every]:
            base = base_by_time.get(round(t * 1e9))
            if base is None:
                continue
            R_world_base = pin.Quaternion(base[3:7]).normalized().toRotationMatrix()
            n = len(row) // 3
            out.append(
                (
                    t,
                    RobotState(
                        base[:3],
                        base[3:7],
                        rotate6(R_world_base, base[7:13]),
                        row[:n],
                        row[n : 2 * n],
                    ),
                )
            )
        return out


def _layout(kind: str, first) -> tuple[templates.MessageTemplate, tuple[str, ...]] | None:
    """(the template of the layout the package's nodes publish ``kind`` in, given the topic's
    first message; its blocks in row order), or None when there is none for this kind or that
    message (no joints, an empty command): its messages are then deserialized one by one."""
    try:
        return _template(kind, first)
    except ValueError:
        return None


def _template(kind: str, first) -> tuple[templates.MessageTemplate, tuple[str, ...]] | None:
    if kind in ("joints", "true_joints"):
        return templates.joint_state_template(list(first.name)), ("position", "velocity", "effort")
    if kind in ("base", "true_base", "target"):
        template = templates.odometry_template(first.header.frame_id, first.child_frame_id)
        return template, ("pose", "twist")
    if kind in ("wrench", "nominal_wrench", "wrench_used"):
        return templates.wrench_template(first.header.frame_id), ("wrench",)
    if kind in ("twist", "twist_desired"):
        return templates.twist_stamped_template(first.header.frame_id), ("twist",)
    if kind in ("pose", "pose_desired", "base_nominal"):
        return templates.pose_stamped_template(first.header.frame_id), ("pose",)
    if kind == "command":
        return templates.command_template(len(first.data)), ("data",)
    return None


def _series(kind: str, raws: list[bytes], deserialize) -> tuple[np.ndarray, np.ndarray]:
    """(stamps [s], rows) of one series in the bag's order: read at the template's offsets
    where a message has the nodes' layout (the per-step topics: nine tenths of a bag), and
    deserialized where it has not (another publisher's, a tool's, a foreign tag)."""
    stamps = np.full(len(raws), np.nan)
    layout = _layout(kind, deserialize(raws[0]))
    if layout is None:
        matched, rows = np.zeros(len(raws), dtype=bool), None
    else:
        template, blocks = layout
        matched, ns, values = template.read_all(raws)
        stamps[matched] = ns * 1e-9
        rows = np.empty((len(raws), sum(values[block].shape[1] for block in blocks)))
        rows[matched] = np.hstack([values[block] for block in blocks])
    others = np.flatnonzero(~matched)
    read = [_row(kind, deserialize(raws[i])) for i in others]
    stamps[others] = [np.nan if ns is None else ns * 1e-9 for ns, _ in read]
    if rows is None:
        return stamps, np.array([row for _, row in read], dtype=float)
    if read:
        rows[others] = [row for _, row in read]
    return stamps, rows


#: the packages whose exceptions say that a bag cannot be read
_BAG_LIBRARIES = {"rosbags", "mcap", "zstandard", "backports", "lz4", "yaml", "struct"}


class BagError(ValueError):
    """A bag that cannot be read: one line naming the file and what is wrong with it."""


@contextmanager
def _bag_reader(path: str | Path) -> Iterator[AnyReader]:
    """``rosbags``' reader of the bag at ``path``; whatever it raises on a damaged bag (a
    chunk that does not decompress, a file cut short, a missing metadata.yaml) becomes one
    :class:`BagError` that names the file and the part of it that cannot be read."""
    cut = truncated(path)
    if cut:
        raise BagError(cut)
    try:
        with AnyReader([Path(path)]) as reader:
            yield reader
    except BagError:
        raise
    except Exception as error:  # the bag library's errors, and what they let through
        try:
            where = damage(path)
        except (OSError, ValueError):
            where = None
        library = type(error).__module__.split(".")[0] in _BAG_LIBRARIES
        if where is None and not library:
            raise  # not the bag: a fault of this code, with its traceback
        raise BagError(where or f"{path}: cannot read the bag: {error}") from error


def read_run(path: str | Path, contact_time: float = 0.0) -> RunData:
    """The series of the bag at ``path``, from the contact on: samples stamped before
    ``contact_time`` (the pre-contact phase) are left out and times count from the contact
    (``counts`` stay the topics' message counts). BagError names what cannot be read."""
    run = RunData(path=str(path))
    raws: dict[str, list[bytes]] = {}
    with _bag_reader(path) as reader:
        for connection in reader.connections:
            run.counts[connection.topic] = connection.msgcount
            run.msgtypes[connection.topic] = connection.msgtype
        wanted = [
            c for c in reader.connections if c.topic in SERIES or c.topic == topics.SIM_STATUS.name
        ]
        last_status = None
        # rosbags reads every connection when given none: a bag of no run's topics reads none
        for connection, _, raw in reader.messages(connections=wanted) if wanted else ():
            if connection.topic == topics.SIM_STATUS.name:  # in log time: the last one wins
                last_status = (raw, connection.msgtype)
                continue
            raws.setdefault(connection.topic, []).append(raw)
        if last_status is not None:
            run.status = json.loads(reader.deserialize(*last_status).data)
        series = {
            SERIES[topic]: _series(
                SERIES[topic],
                messages,
                lambda raw, t=run.msgtypes[topic]: reader.deserialize(raw, t),
            )
            for topic, messages in raws.items()
        }
    for topic in raws:
        stamped = series[SERIES[topic]][0]
        stamped = stamped[~np.isnan(stamped)]
        run.repeats[topic] = len(stamped) - len(np.unique(stamped))
    for kind, (stamps, rows) in series.items():
        # by stamp: the bag's log times order messages by arrival, and a command is logged
        # at the newest state stamp the recorder had seen, which may be the next one
        order = np.argsort(stamps, kind="stable")
        time = stamps[order] - contact_time
        keep = ~(time < -1e-9)  # a message without a stamp (nan) is kept
        run.time[kind] = time[keep]
        run.data[kind] = rows[order][keep]
    return run


def read_description(path: str | Path) -> str:
    """The first ``/robot_description`` of the bag at ``path`` (the URDF simulated, with the
    target as a link). Raises ValueError when the bag has none or cannot be read."""
    with _bag_reader(path) as reader:
        wanted = [c for c in reader.connections if c.topic == topics.ROBOT_DESCRIPTION.name]
        for connection, _, raw in reader.messages(connections=wanted) if wanted else ():
            return reader.deserialize(raw, connection.msgtype).data
    raise ValueError(f"{path}: no {topics.ROBOT_DESCRIPTION.name} recorded")


def momentum_series(run: RunData, robot, target: TargetParams, every: int = 100) -> np.ndarray:
    """Total momentum of the compound (world, about the world origin) every ``every`` states,
    from the plant's joint states and the base odometry and the true target."""
    compound = Compound(robot, target)
    return np.array(
        [
            compound.momentum(robot.q_forward(state), robot.v_forward(state))
            for _, state in run.states(every)
        ]
    )


#: The simulator's topics published at every step (the others at their own periods).
PER_STEP_TOPICS = (topics.JOINT_STATES, topics.WRIST_WRENCH, topics.BASE_ODOM)


def telemetry_count(steps: int, step_ns: int, contact_ns: int, telemetry_ns: int) -> int:
    """How many times a lock-step controller publishes its telemetry in a run of ``steps``
    steps of ``step_ns``: at the states from the contact on whose stamp is a multiple of
    ``telemetry_ns`` (every one for 0)."""
    stamps = np.arange(steps + 1, dtype=np.int64) * step_ns
    due = stamps[stamps >= contact_ns]
    return len(due) if telemetry_ns == 0 else int(np.count_nonzero(due % telemetry_ns == 0))


def lost_messages(run: RunData, steps: int, telemetry: int | None = None) -> int:
    """Messages missing from the bag of a run that took ``steps`` steps: of
    :data:`PER_STEP_TOPICS` (each published steps + 1 times, the initial state included),
    and of the controller's telemetry topics when ``telemetry`` (:func:`telemetry_count`)
    says how many each should hold. A recorder that fell more than ``topics.QUEUE_DEPTH``
    messages behind lost the oldest; one stopped before its publishers' resends, the newest.
    A state published again (``run.repeats``) does not stand in for a lost one."""
    expected = [(topic, steps + 1) for topic in PER_STEP_TOPICS]
    if telemetry is not None:
        expected += [(topic, telemetry) for topic in topics.TELEMETRY_TOPICS]
    return sum(
        max(0, count - run.counts.get(topic.name, 0) + run.repeats.get(topic.name, 0))
        for topic, count in expected
    )


def summarize(
    run: RunData, robot=None, target: TargetParams | None = None, task_frame: str = "base"
) -> dict:
    """The numbers the results table reports for one run; the task errors of
    :func:`task_errors` (the ground truth where it was recorded and ``robot`` is given)."""
    summary: dict = {"messages": dict(run.counts)}
    truth = robot is not None and run.has("true_joints") and run.has(run.plant_base)
    telemetry = all(run.has(name) for name in ("twist", "pose"))
    if run.has("twist_desired") and run.has("pose_desired") and (truth or telemetry):
        t, error, _ = task_errors(run, robot, task_frame) if truth else task_errors(run, None)
        error = np.abs(error)
        tail = t >= t[-1] - 1.0
        summary["final_velocity_error_linear"] = float(error[tail, :3].max())
        summary["final_velocity_error_angular"] = float(error[tail, 3:].max())
        summary["sim_time"] = float(t[-1])
    if run.has("wrench"):
        force = np.linalg.norm(run.data["wrench"][:, :3], axis=1)
        torque = np.linalg.norm(run.data["wrench"][:, 3:], axis=1)
        summary.update(
            peak_force=float(force.max()),
            final_force=float(force[-1]),
            peak_torque=float(torque.max()),
            final_torque=float(torque[-1]),
        )
    if run.has("command"):
        summary["peak_joint_torque"] = float(np.abs(run.data["command"]).max())
    if run.has("estimate"):
        summary["estimate"] = run.data["estimate"][-1].tolist()
        if target is not None:
            covariance = (
                run.data["estimate_covariance"][-1].reshape(10, 10)
                if run.has("estimate_covariance")
                else None
            )
            summary["identification"] = identification_error(
                run.data["estimate"][-1], covariance, target.inertia_in_ee()
            ).as_dict()
    if robot is not None and target is not None and run.has("joints") and run.has(run.plant_base):
        h = momentum_series(run, robot, target)
        summary["momentum_drift"] = float(
            np.max(np.linalg.norm(h - h[0], axis=1)) / np.linalg.norm(h[0])
        )
    return summary


def task_errors(
    run: RunData, robot, task_frame: str = "base"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, twist error, pose error) of the end-effector in the task frame against the
    controller's desired pose and twist (``/impedance/pose_desired``, ``twist_desired``): from
    the simulator's ground truth and the base odometry where it was recorded (and ``robot``
    given), else the controller's own telemetry (what it measured: the plant's state with the
    ideal sensor). Computed once per run, robot and task frame (the arrays are read-only)."""
    if robot is None or not run.has("true_joints"):
        robot, task_frame = None, "telemetry"
    for known, frame, result in run._task_errors:
        if known is robot and frame == task_frame:
            return result
    result = _task_errors(run, robot, task_frame)
    for array in result:
        array.flags.writeable = False
    run._task_errors.append((robot, task_frame, result))
    return result


def _task_errors(
    run: RunData, robot, task_frame: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if robot is None:
        n = min(len(run.data["pose"]), len(run.data["pose_desired"]), len(run.data["twist"]))
        poses = [pin.XYZQUATToSE3(row) for row in run.data["pose"][:n]]
        desired = [pin.XYZQUATToSE3(row) for row in run.data["pose_desired"][:n]]
        return (
            run.time["twist"][:n],
            run.data["twist"][:n] - run.data["twist_desired"][:n],
            np.array([pose_error(a, b) for a, b in zip(poses, desired, strict=True)]),
        )
    desired_by_time = {
        round(t * 1e9): (pose, twist)
        for t, pose, twist in zip(
            run.time["pose_desired"],
            run.data["pose_desired"],
            run.data["twist_desired"],
            strict=False,  # the telemetry's last sample may lack its twist
        )
    }
    time, twist_errors, pose_errors = [], [], []
    for t, state in run.states():
        wanted = desired_by_time.get(round(t * 1e9))
        if wanted is None:
            continue
        pose, twist = task_pose_twist(robot, state, task_frame)
        time.append(t)
        twist_errors.append(twist - wanted[1])
        pose_errors.append(pose_error(pose, pin.XYZQUATToSE3(wanted[0])))
    return np.array(time), np.array(twist_errors), np.array(pose_errors)


def judge_run(
    run: RunData,
    robot,
    target: TargetParams,
    counters: dict,
    duration: float,
    singularity_threshold: float = 1e-3,
    bands: VerdictBands = VerdictBands(),
    task_frame: str = "base",
    plan_duration: float = 0.0,
) -> Verdict:
    """The verdict (:func:`.verdict.judge`) of a recorded run, judged by the plant's own
    state: the task errors of :func:`task_errors`; the joint rates, the singular-value ratio
    of J and the momentum from the plant's joint states (the ground truth where recorded)
    and the base odometry; the torques clipped at the URDF limits from the commands; the stop
    and speed-limit events from the simulator's final status ``counters``."""
    k = robot.n_joints
    time, twist_error, pose_errors = task_errors(run, robot, task_frame)
    joints = run.data[run.plant_joints]
    ratio = []
    for row in joints[::10]:
        sigma = np.linalg.svd(
            relative_kinematics(robot, row[:k], row[k : 2 * k]).J, compute_uv=False
        )
        ratio.append(sigma[-1] / sigma[0])
    series = SimpleNamespace(
        time=time,
        true_twist_error=twist_error,
        true_pose_error=pose_errors,
        stop_contacts=np.array([counters.get("stop_contacts", 0)]),
        speed_limit_events=np.array([counters.get("speed_limit_events", 0)]),
        sigma_ratio=np.array(ratio),
        damped=np.array(ratio) < singularity_threshold,
        saturated=(
            np.any(np.abs(run.data["command"]) >= robot.effort_limit * (1 - 1e-12), axis=1)
            if run.has("command")
            else np.zeros(0, dtype=bool)
        ),
        momentum=momentum_series(run, robot, target),
        joint_velocities=joints[:, k : 2 * k],
        diverged=bool(counters.get("diverged", False)),
    )
    return judge(series, robot.velocity_limit, duration, bands, plan_duration)
