"""``bag_reindex``: make a rosbag2 MCAP directory readable again after a crash.

    bag_reindex BAG [BAG ...]

A recorder killed with SIGKILL leaves an MCAP without its summary and footer and a
directory without ``metadata.yaml``: ``rosbags`` and the ``mcap`` reader refuse it. This
tool reads every complete record of the damaged file in order (chunks already on disk:
the recorder writes one every ``chunk_messages`` messages or ``flush_period``), writes
them to a new MCAP with a summary and ``metadata.yaml`` (rosbag2 format 8, as
``ros2 bag reindex`` would), and keeps the damaged file beside it as ``*.mcap.damaged``.
A bag that already has its metadata is left alone. Exit status 0 when every bag is
readable afterwards, 1 otherwise.
"""

from __future__ import annotations

import struct
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore

from ..protocol.bags import ROS_DISTRO
from .cli import tool_parser


@dataclass(frozen=True)
class Reindexed:
    """What :func:`reindex` did: the bag, the messages kept, and whether the file ended in
    the middle of a record (what was in the recorder's memory is lost)."""

    path: Path
    messages: int
    truncated: bool
    already_readable: bool = False


def _salvage(mcap_path: Path) -> tuple[dict, dict, list, bool]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    truncated = False
    with open(mcap_path, "rb") as handle:
        try:
            for record in StreamReader(handle, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
        except (McapError, EOFError, struct.error, ValueError):
            truncated = True  # the last, unfinished record: everything before it is kept
    return schemas, channels, messages, truncated


def reindex(bag: str | Path) -> Reindexed:
    """Rebuild ``bag`` (a rosbag2 directory with one MCAP file) in place."""
    bag = Path(bag)
    files = sorted(bag.glob("*.mcap"))
    if not bag.is_dir() or len(files) != 1:
        raise ValueError(
            f"{bag}: not a rosbag2 directory with one .mcap file ({len(files)} found)"
        )
    if (bag / "metadata.yaml").exists():
        return Reindexed(bag, -1, False, already_readable=True)
    mcap_path = files[0]
    schemas, channels, messages, truncated = _salvage(mcap_path)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with tempfile.TemporaryDirectory(dir=bag.parent, prefix=".reindex-") as scratch:
        staging = Path(scratch) / bag.name
        writer = Writer(staging, version=8, storage_plugin=StoragePlugin.MCAP)
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        writer.open()
        connections = {}
        for channel_id, channel in sorted(channels.items()):
            schema = schemas[channel.schema_id]
            qos = channel.metadata.get("offered_qos_profiles", "")
            connections[channel_id] = writer.add_connection(
                channel.topic,
                schema.name,
                typestore=typestore,
                offered_qos_profiles=parse_qos(qos) if qos else (),
            )
        for message in sorted(messages, key=lambda m: m.log_time):
            writer.write(connections[message.channel_id], message.log_time, message.data)
        writer.close()
        # the rebuilt file takes the damaged one's name, in the metadata too
        metadata = yaml.safe_load((staging / "metadata.yaml").read_text())
        info = metadata["rosbag2_bagfile_information"]
        info["ros_distro"] = ROS_DISTRO  # as the recorder marks its bags
        built = info["relative_file_paths"][0]
        info["relative_file_paths"] = [mcap_path.name]
        for entry in info.get("files", []):
            entry["path"] = mcap_path.name
        mcap_path.rename(mcap_path.with_name(mcap_path.name + ".damaged"))
        (staging / built).rename(mcap_path)
        (bag / "metadata.yaml").write_text(yaml.safe_dump(metadata, sort_keys=False))
    return Reindexed(bag, len(messages), truncated)


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("bag_reindex", __doc__)
    parser.add_argument("bags", nargs="+", help="rosbag2 directories")
    args = parser.parse_args(argv)
    status = 0
    for path in args.bags:
        try:
            done = reindex(path)
        except (OSError, ValueError, KeyError) as error:
            print(f"bag_reindex: {path}: {error}", file=sys.stderr)
            status = 1
            continue
        if done.already_readable:
            print(f"{path}: has its metadata.yaml, left alone")
        else:
            print(
                f"{path}: {done.messages} messages kept"
                f"{' (the file ended inside a record)' if done.truncated else ''}"
            )
    return status


if __name__ == "__main__":
    sys.exit(main())
