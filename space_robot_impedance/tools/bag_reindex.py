"""``bag_reindex``: make a damaged rosbag2 MCAP directory readable again.

    bag_reindex BAG [BAG ...] [--out DIR]

A recorder killed with SIGKILL leaves an MCAP without its summary and footer and a
directory without ``metadata.yaml``; a bad disk leaves a chunk that no longer decompresses,
or a data file cut short under a ``metadata.yaml`` that survived. ``rosbags`` and the
``mcap`` reader refuse all of these. This tool reads the file record by record
(:func:`~space_robot_impedance.protocol.bags.scan_mcap`): every intact chunk is kept, a
corrupted one is skipped and named, and the end of a truncated file is where its last
complete record ends. It writes what it kept to a new MCAP with a summary and
``metadata.yaml`` (rosbag2 format 8, as ``ros2 bag reindex`` would). In place, the damaged
file stays beside the new one as ``*.mcap.damaged`` (and a damaged ``metadata.yaml`` as
``metadata.yaml.damaged``); with ``--out DIR`` the bag is written to ``DIR/<its name>``
and the original is not touched (for a disk with no room beside the bag). A bag whose every
record reads is left alone.

Exit status 0 when every bag is readable afterwards with all that was complete on disk
(a truncated last record is what a killed recorder leaves: said, not an error), 1 when a
corrupted part had to be skipped (each one named) or a bag could not be rebuilt.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore

from ..protocol.bags import ROS_DISTRO, LostPart, Scan, bag_file, scan_mcap
from .cli import tool_parser


@dataclass(frozen=True)
class Reindexed:
    """What :func:`reindex` did: the bag written, the messages kept, whether the file ended
    in the middle of a record (what was in the recorder's memory is lost), and the parts
    of the file that could not be read."""

    path: Path
    messages: int
    truncated: bool
    already_readable: bool = False
    lost: list[LostPart] = field(default_factory=list)


def _write(scan: Scan, staging: Path) -> str:
    """The kept records as a new bag in ``staging`` (which must not exist); its file name."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    writer = Writer(staging, version=8, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    connections = {}
    for channel_id, channel in sorted(scan.channels.items()):
        if channel.schema_id not in scan.schemas:
            continue  # its schema was in a lost part: its messages cannot be typed
        qos = channel.metadata.get("offered_qos_profiles", "")
        connections[channel_id] = writer.add_connection(
            channel.topic,
            scan.schemas[channel.schema_id].name,
            typestore=typestore,
            offered_qos_profiles=parse_qos(qos) if qos else (),
        )
    for message in sorted(scan.messages, key=lambda m: m.log_time):
        if message.channel_id in connections:
            writer.write(connections[message.channel_id], message.log_time, message.data)
    writer.close()
    metadata = yaml.safe_load((staging / "metadata.yaml").read_text())
    metadata["rosbag2_bagfile_information"]["ros_distro"] = ROS_DISTRO  # as the recorder marks
    (staging / "metadata.yaml").write_text(yaml.safe_dump(metadata, sort_keys=False))
    return metadata["rosbag2_bagfile_information"]["relative_file_paths"][0]


def _rename_file(bag: Path, built: str, name: str) -> None:
    """The rebuilt file ``built`` of ``bag`` takes the name ``name``, in the metadata too."""
    (bag / built).rename(bag / name)
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())
    info = metadata["rosbag2_bagfile_information"]
    info["relative_file_paths"] = [name]
    for entry in info.get("files", []):
        entry["path"] = name
    (bag / "metadata.yaml").write_text(yaml.safe_dump(metadata, sort_keys=False))


def reindex(bag: str | Path, out: str | Path | None = None) -> Reindexed:
    """Rebuild ``bag`` (a rosbag2 directory with one MCAP file) in place, or into
    ``out/<its name>`` leaving it as it is."""
    bag = Path(bag)
    mcap_path = bag_file(bag)
    scan = scan_mcap(mcap_path)
    readable = (bag / "metadata.yaml").exists() and not scan.lost and not scan.truncated
    if readable and out is None:
        return Reindexed(bag, -1, False, already_readable=True)
    if out is not None:
        target = Path(out) / bag.name
        if target.exists():
            raise ValueError(f"--out {out}: {target} exists already")
        Path(out).mkdir(parents=True, exist_ok=True)
        built = _write(scan, target)
        _rename_file(target, built, mcap_path.name)
        return Reindexed(target, len(scan.messages), scan.truncated, lost=scan.lost)
    with tempfile.TemporaryDirectory(dir=bag.parent, prefix=".reindex-") as scratch:
        staging = Path(scratch) / bag.name
        built = _write(scan, staging)
        mcap_path.rename(mcap_path.with_name(mcap_path.name + ".damaged"))
        if (bag / "metadata.yaml").exists():
            (bag / "metadata.yaml").rename(bag / "metadata.yaml.damaged")
        shutil.move(staging / built, bag / built)
        shutil.move(staging / "metadata.yaml", bag / "metadata.yaml")
    _rename_file(bag, built, mcap_path.name)
    return Reindexed(bag, len(scan.messages), scan.truncated, lost=scan.lost)


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("bag_reindex", __doc__)
    parser.add_argument("bags", nargs="+", help="rosbag2 directories")
    parser.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="write each rebuilt bag to DIR/<its name>, leaving the original as it is "
        "(default: in place)",
    )
    args = parser.parse_args(argv)
    status = 0
    for path in args.bags:
        try:
            done = reindex(path, args.out)
        except OSError as error:
            free = shutil.disk_usage(Path(path).resolve().parent).free
            print(
                f"bag_reindex: {path}: {error} ({free / 2**20:.1f} MiB free beside it): "
                "give --out DIR on a disk with room",
                file=sys.stderr,
            )
            status = 1
            continue
        except (ValueError, KeyError) as error:
            print(f"bag_reindex: {path}: {error}", file=sys.stderr)
            status = 1
            continue
        if done.already_readable:
            print(f"{path}: every record reads, left alone")
            continue
        print(
            f"{done.path}: {done.messages} messages kept"
            f"{' (the file ended inside a record)' if done.truncated else ''}"
        )
        for part in done.lost:
            print(f"bag_reindex: {path}: lost {part}", file=sys.stderr)
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main())
