"""Damaged bags, without ROS: a chunk that no longer decompresses, a data file cut short under
its metadata. bag_reindex keeps every intact chunk and names what it cannot keep; the tools
that read bags say in one line which file and which part cannot be read."""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from space_robot_impedance.protocol.bags import damage, scan_mcap
from space_robot_impedance.study.runs.bag_analysis import BagError, read_run
from space_robot_impedance.tools import bag_reindex, plot_figures, render

CHUNKS, PER_CHUNK = 6, 50
STATUS = "/free_floating_sim/status"  # a topic the bag analysis reads


def _bag(folder: Path) -> Path:
    """A bag of CHUNKS zstd chunks of PER_CHUNK simulator statuses (strings) each, as the
    recorder writes them (a chunk closed every so many messages)."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    String = typestore.types["std_msgs/msg/String"]
    writer = Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    chatter = writer.add_connection(STATUS, "std_msgs/msg/String", typestore=typestore)
    for k in range(CHUNKS * PER_CHUNK):
        data = typestore.serialize_cdr(
            String(data=json.dumps({"step": k, "pad": "x" * 200})), String.__msgtype__
        )
        writer.write(chatter, k * 1_000_000, data)
        if (k + 1) % PER_CHUNK == 0:
            writer.storage.close_chunk()
    writer.close()
    return folder


def _chunks(mcap: Path) -> list[tuple[int, int]]:
    """(offset, length) of each chunk record of the file."""
    data, position, found = mcap.read_bytes(), 8, []
    while position + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, position)
        if opcode == 0x06:
            found.append((position, length))
        position += 9 + length
    return found


@pytest.fixture
def corrupted(tmp_path) -> tuple[Path, int]:
    """A bag whose third chunk no longer decompresses; the chunk's offset."""
    bag = _bag(tmp_path / "run_bag")
    mcap = next(bag.glob("*.mcap"))
    offset, length = _chunks(mcap)[2]
    data = bytearray(mcap.read_bytes())
    for i in range(offset + 80, offset + 9 + length - 8):
        data[i] ^= 0x5A
    mcap.write_bytes(bytes(data))
    return bag, offset


def test_a_corrupted_chunk_costs_its_own_messages_only(corrupted):
    bag, offset = corrupted
    scan = scan_mcap(next(bag.glob("*.mcap")))
    assert len(scan.messages) == (CHUNKS - 1) * PER_CHUNK and not scan.truncated
    assert [part.offset for part in scan.lost] == [offset]
    assert "chunk unreadable" in str(scan.lost[0])
    line = damage(bag)
    assert (
        f"bag.mcap: {scan.lost[0].length} bytes at byte {offset}"
        in line.replace("run_bag.mcap", "bag.mcap")
        and "\n" not in line
    )
    with pytest.raises(BagError, match=f"at byte {offset}: chunk unreadable"):
        read_run(bag)


def test_bag_reindex_keeps_every_intact_chunk_and_names_the_lost_one(corrupted, tmp_path, capsys):
    bag, offset = corrupted
    elsewhere = tmp_path / "rescued"
    assert bag_reindex.main([str(bag), "--out", str(elsewhere)]) == 1
    err = capsys.readouterr().err
    assert "lost" in err and f"at byte {offset}" in err
    assert damage(bag) is not None  # --out leaves the original as it is
    kept = read_run(elsewhere / bag.name)
    assert kept.counts[STATUS] == (CHUNKS - 1) * PER_CHUNK
    assert bag_reindex.main([str(bag)]) == 1  # in place: the damaged file kept beside
    assert read_run(bag).counts[STATUS] == (CHUNKS - 1) * PER_CHUNK
    mcap = next(bag.glob("*.mcap")).name
    names = sorted(p.name for p in bag.iterdir())
    assert names == ["metadata.yaml", "metadata.yaml.damaged", mcap, f"{mcap}.damaged"]
    assert bag_reindex.main([str(bag)]) == 0 and "left alone" in capsys.readouterr().out


def test_a_data_file_cut_short_under_its_metadata_is_repaired(tmp_path, capsys):
    """The metadata.yaml survived, the data file did not: it used to be 'left alone' and
    stay unreadable."""
    bag = _bag(tmp_path / "cut")
    mcap = next(bag.glob("*.mcap"))
    offset, _ = _chunks(mcap)[4]
    with mcap.open("r+b") as handle:
        handle.truncate(offset + 100)  # inside the fifth chunk
    with pytest.raises(BagError, match="the file ends inside a record"):
        read_run(bag)
    assert bag_reindex.main([str(bag)]) == 0  # what a killed recorder leaves: said, no error
    assert "ended inside a record" in capsys.readouterr().out
    assert read_run(bag).counts[STATUS] == 4 * PER_CHUNK


def test_the_tools_say_in_one_line_which_part_of_which_file_is_unreadable(
    corrupted, tmp_path, capsys
):
    bag, offset = corrupted
    for tool, args in (
        (render.main, [str(bag), "--out", str(tmp_path / "c.gif")]),
        (plot_figures.main, ["--case1", str(bag), "--out", str(tmp_path / "figures")]),
    ):
        assert tool(args) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and f"at byte {offset}: chunk unreadable" in err, err
        assert "bag_reindex" in err and "Traceback" not in err


def test_an_intact_bag_has_no_damage(tmp_path):
    bag = _bag(tmp_path / "fine")
    assert damage(bag) is None
    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    assert bag_reindex.main([str(copy)]) == 0
    assert sorted(p.name for p in copy.iterdir()) == sorted(p.name for p in bag.iterdir())
