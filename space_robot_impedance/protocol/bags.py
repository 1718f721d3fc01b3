"""What the package's bags say of themselves, without the core: the recorder and
``bag_reindex`` need only this. :func:`scan_mcap` reads an MCAP file record by record, so that
a corrupted chunk costs only its own messages and is named."""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass, field
from pathlib import Path

#: the distribution a bag's ``metadata.yaml`` names, as rosbag2 Jazzy writes it
ROS_DISTRO = "jazzy"


def mark_jazzy(bag: Path) -> None:
    """Name the distribution in a bag's ``metadata.yaml`` as rosbag2 Jazzy does (rosbags
    writes ``ros_distro: rosbags``); the rest of the file is what ``ros2 bag`` reads already."""
    metadata = Path(bag) / "metadata.yaml"
    text = metadata.read_text()
    metadata.write_text(text.replace("ros_distro: rosbags", f"ros_distro: {ROS_DISTRO}", 1))


@dataclass(frozen=True)
class LostPart:
    """A part of an MCAP file that could not be read: where, how long, and why."""

    offset: int  # bytes from the start of the file
    length: int
    why: str

    def __str__(self) -> str:
        return f"{self.length} bytes at byte {self.offset}: {self.why}"


@dataclass
class Scan:
    """What :func:`scan_mcap` read: the schemas, channels and messages of every intact
    record, in file order, and the parts it had to skip."""

    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)
    lost: list[LostPart] = field(default_factory=list)
    truncated: bool = False  # the file ends inside a record (a recorder killed mid-write)


_MAGIC = b"\x89MCAP0\r\n"
_CHUNK = 0x06
_RECORD_HEADER = struct.Struct("<BQ")  # opcode, content length


def scan_mcap(path: str | Path) -> Scan:
    """Every intact record of the MCAP file ``path``, record by record: a chunk whose data
    is corrupted (CRC, decompression) is skipped and named, and reading goes on with the next
    record; a record whose length runs past the end is where a truncated file ends."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import breakup_chunk

    readers = {0x03: Schema, 0x04: Channel, 0x05: Message, _CHUNK: Chunk}
    data = Path(path).read_bytes()
    scan = Scan()
    if not data.startswith(_MAGIC):
        scan.lost.append(LostPart(0, len(data), "no MCAP magic at the start"))
        return scan
    position = len(_MAGIC)
    while position + _RECORD_HEADER.size <= len(data):
        opcode, length = _RECORD_HEADER.unpack_from(data, position)
        start, end = position + _RECORD_HEADER.size, position + _RECORD_HEADER.size + length
        if end > len(data):
            break
        position = end
        if opcode not in readers:
            continue  # indexes, statistics, the footer: rebuilt by whoever writes the bag
        try:
            record = readers[opcode].read(ReadDataStream(io.BytesIO(data[start:end])))
            records = breakup_chunk(record, validate_crc=True) if opcode == _CHUNK else [record]
        except Exception as error:  # what a corrupted record raises varies with the library
            kind = "chunk" if opcode == _CHUNK else readers[opcode].__name__.lower()
            scan.lost.append(LostPart(start - 9, end - start + 9, f"{kind} unreadable: {error}"))
            continue
        for item in records:
            if isinstance(item, Schema):
                scan.schemas[item.id] = item
            elif isinstance(item, Channel):
                scan.channels[item.id] = item
            elif isinstance(item, Message):
                scan.messages.append(item)
    scan.truncated = data[position:] != _MAGIC
    return scan


def bag_file(bag: str | Path) -> Path:
    """The one MCAP file of a rosbag2 directory; ValueError naming what is there otherwise."""
    bag = Path(bag)
    files = sorted(bag.glob("*.mcap")) if bag.is_dir() else []
    if len(files) != 1:
        raise ValueError(
            f"{bag}: not a rosbag2 directory with one .mcap file ({len(files)} found)"
        )
    return files[0]


def damage(bag: str | Path) -> str | None:
    """One line naming the file and the first part of it that cannot be read, or None when
    every record of the bag's MCAP file reads."""
    path = bag_file(bag)
    scan = scan_mcap(path)
    if scan.lost:
        more = f" (and {len(scan.lost) - 1} more)" if len(scan.lost) > 1 else ""
        return f"{path}: {scan.lost[0]}{more}: bag_reindex {bag} keeps the rest"
    return truncated(bag) if scan.truncated else None


def truncated(bag: str | Path) -> str | None:
    """One line when the bag's MCAP file does not end with the closing magic (cut short: a
    recorder killed, a full disk), else None; it reads only the file's last bytes. A folder
    without one MCAP file is left to the bag reader to refuse."""
    try:
        path = bag_file(bag)
    except ValueError:
        return None
    with path.open("rb") as handle:
        handle.seek(max(0, path.stat().st_size - len(_MAGIC)))
        if handle.read() == _MAGIC:
            return None
    return f"{path}: the file ends inside a record: bag_reindex {bag} keeps what is complete"
