"""``bag_recorder``: record topics to a rosbag2 directory (MCAP) without rosbag2.

    bag_recorder --ros-args -p output:=runs/case1_bag [-p topics:="['/joint_states', ...]"]

For machines where ROS 2 comes from PyPI wheels (no ``ros2 bag``). Subscribes *raw*: the
serialized CDR bytes as they arrived on the wire are written unchanged, with the
``rosbags`` library, so ``ros2 bag info/play``, ``rosbags`` and Foxglove read the bag.
The package's own topics are subscribed at start-up (reliable, volatile, as the nodes offer
them); any other topic once a publisher appears, with that publisher's reliability and
durability. Queues are deep, and the QoS is stored in the bag's metadata.
Log times are the header stamp of each stamped message (simulation time from the
simulator), and the newest header stamp seen for unstamped ones (commands, ``/clock``,
status), so a foreign ``/clock`` publisher cannot re-time the bag. SIGINT/SIGTERM close the
bag with its metadata once the recorder has taken what is still coming to it: it records on
for ``drain_time`` (beyond the heartbeat period after which its publishers' reliable writers
resend what it lost in transport: 3 s by Fast DDS's default, 0.1 s with the package's
``config/fastdds.xml``) and until nothing has come for 0.5 s, 4.5 s more at most; a second
signal closes it at once. A recorder that is behind when it is stopped loses nothing.
Crash safety: a chunk is written to disk every ``chunk_messages`` messages and every
``flush_period`` seconds, so a SIGKILL loses at most that much; ``bag_reindex`` makes such a
bag readable again. A disk that refuses a write (full, a quota, an I/O error) stops the
recording cleanly: one error line names the bag, the error and the free space left, the
bag is closed with what reached the disk if it can be, and the recorder exits with status 1
(the runner fails the run; the simulator sees a reader it waited for leave).
"""

from __future__ import annotations

import os
import shutil
import struct
import sys
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from .. import topics
from ..params.recorder import RECORDER_PARAMETERS as PARAMETERS
from ..params.resources import RECORDER_TRANSPORT
from ..params.schema import ParameterError
from ..protocol.bags import mark_jazzy
from ..topics import QUEUE_DEPTH
from .node_main import run_node
from .params import declare_and_read
from .qos import message_class


def _bag_qos(reliability: ReliabilityPolicy, durability: DurabilityPolicy) -> Qos:
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        QUEUE_DEPTH,
        QosReliability.RELIABLE
        if reliability == ReliabilityPolicy.RELIABLE
        else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL
        if durability == DurabilityPolicy.TRANSIENT_LOCAL
        else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


def header_stamp_ns(data: bytes) -> int:
    """The header stamp of a serialized message whose first field is a std_msgs/Header:
    after the 4-byte CDR encapsulation, int32 sec and uint32 nanosec."""
    sec, nanosec = struct.unpack("<iI" if data[1] == 1 else ">iI", data[4:12])
    return sec * 1_000_000_000 + nanosec


class BagRecorderNode(Node):
    """The recorder node. ``beside_its_publishers``: composed in their process, where no
    transport carries what it records (no advice on the transport); ``**kwargs`` go to
    ``rclpy.node.Node``."""

    NODE_NAME = topics.RECORDER_NODE
    PARAMETERS = PARAMETERS

    def __init__(self, beside_its_publishers: bool = False, **kwargs) -> None:
        super().__init__(self.NODE_NAME, **kwargs)
        values = declare_and_read(self, self.PARAMETERS)
        self.output = values["output"]
        if os.path.exists(self.output):
            raise ParameterError(f"parameter 'output' = {self.output!r}: already exists")
        self.topics = list(values["topics"])
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.output, version=8, storage_plugin=StoragePlugin.MCAP)
        # zstd chunks, as ros2 bag record's default MCAP profile writes them
        self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.stamped: dict[str, bool] = {}
        self.counts: dict[str, int] = {}
        self.newest_stamp_ns = 0
        self.chunk_messages, self.unflushed = values["chunk_messages"], 0
        self.drain_time = values["drain_time"]
        self.done, self.exit_code = False, 0  # set when the disk refuses a write
        self._closed = False
        try:
            for topic in self.topics:  # the package's own at once: none missed in discovery
                if (type_name := topics.topic_type(topic)) is not None:
                    self._subscribe(
                        topic, type_name, ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE
                    )
            self._discover()
        except BaseException:  # SIGINT while subscribing: the bag is closed all the same
            self._close_bag()
            raise
        # a steady clock: discovery must run while simulation time stands still
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._discover, clock=steady)
        self.create_timer(values["flush_period"], self._flush, clock=steady)
        ((variable, transport),) = RECORDER_TRANSPORT.items()
        # said before "recording", which it qualifies
        if os.environ.get(variable) != transport and not beside_its_publishers:
            self.get_logger().warning(
                f"{variable} is not {transport}: over shared memory Fast DDS drops a reader "
                "that stalls for over a second and this bag would lose the rest of the run; "
                f"start the recorder with {variable}={transport} (run_scenarios and the launch "
                "file do)"
            )
        self.get_logger().info(f"recording {len(self.topics)} topics to {self.output}")

    def _discover(self) -> None:
        """Subscribe to each other topic once it has a publisher, with that publisher's QoS."""
        if all(topic in self.connections for topic in self.topics):
            return  # no graph query at 20 Hz for a whole run (as the simulator's watchdog did)
        types = dict(self.get_topic_names_and_types())
        for topic in self.topics:
            if topic in self.connections or topic not in types:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                offered = publishers[0].qos_profile
                self._subscribe(topic, types[topic][0], offered.reliability, offered.durability)

    def _subscribe(
        self,
        topic: str,
        type_name: str,
        reliability: ReliabilityPolicy,
        durability: DurabilityPolicy,
    ) -> None:
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=QUEUE_DEPTH,
            reliability=reliability,
            durability=durability,
        )
        self.connections[topic] = self.writer.add_connection(
            topic,
            type_name,
            typestore=self.typestore,
            offered_qos_profiles=[_bag_qos(reliability, durability)],
        )
        self.counts[topic] = 0
        self.stamped[topic] = self.typestore.get_msgdef(type_name).fields[0][0] == "header"
        self.create_subscription(
            message_class(type_name),
            topic,
            lambda data, t=topic: self._write(t, data),
            qos,
            raw=True,
        )

    def _write(self, topic: str, data: bytes) -> None:
        if self.done:
            return
        if self.stamped[topic] and len(data) >= 12:
            self.newest_stamp_ns = header_stamp_ns(data)
        try:
            self.writer.write(self.connections[topic], self.newest_stamp_ns, data)
        except OSError as error:
            self._disk_refused(error)
            return
        self.counts[topic] += 1
        self.unflushed += 1
        if self.unflushed >= self.chunk_messages:
            self._flush()

    def received(self) -> int:
        return sum(self.counts.values())

    def _flush(self) -> None:
        """Close the pending chunk and push it to the file (rosbags' MCAP writer keeps a chunk
        in memory up to 1 MiB otherwise)."""
        if self.done:
            return
        storage = self.writer.storage
        try:
            if storage.chunk.bio.tell():
                storage.close_chunk()
            storage.bio.flush()
        except OSError as error:
            self._disk_refused(error)
            return
        self.unflushed = 0

    def _disk_refused(self, error: OSError) -> None:
        """Stop recording: say so once, with the free space, close what can be closed, and
        end the process with status 1."""
        folder = Path(self.output).resolve().parent
        free = shutil.disk_usage(folder).free if folder.exists() else 0
        self.get_logger().error(
            f"cannot write the bag {self.output}: {error.strerror or error} "
            f"({free / 2**20:.1f} MiB free on its disk): recording stopped after "
            f"{self.received()} messages; bag_reindex {self.output} --out DIR rebuilds what "
            "reached the disk"
        )
        self.done, self.exit_code = True, 1
        self._close_bag()

    def destroy_node(self) -> None:
        self._close_bag()
        super().destroy_node()

    def _close_bag(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.writer.close()
            mark_jazzy(Path(self.output))
        except OSError as error:  # the disk that refused a write refuses the summary too
            why = error.strerror or error
            print(
                f"[bag_recorder] the bag {self.output} could not be closed ({why}): "
                f"bag_reindex {self.output} --out DIR rebuilds what reached the disk",
                file=sys.stderr,
            )
            return
        # after SIGINT the context is gone, and with it /rosout: plain stderr
        print(
            f"[bag_recorder] bag closed: {self.received()} messages on "
            f"{len(self.counts)} "
            f"topics in {self.output}",
            file=sys.stderr,
        )


def main(args: list[str] | None = None) -> None:
    # on SIGINT/SIGTERM it takes what its publishers still hold for it before closing the bag
    sys.exit(run_node(BagRecorderNode, args, drains=True))


if __name__ == "__main__":
    main()
