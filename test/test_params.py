"""The parameter layer without ROS: what it writes to disk for the nodes."""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
from pathlib import Path

from helpers import CHASER_URDF

from space_robot_impedance.params.common import urdf_file


def test_a_robot_description_goes_to_a_private_file_no_one_can_plant():
    """The text goes to a file created exclusively (0600) in a folder of this process's own
    (0700), never to a predictable name in the shared temporary directory: a file planted
    where the package once wrote it is not loaded."""
    text = Path(CHASER_URDF).read_text().replace('"joint1"', '"planted_check_joint1"')
    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    shared = Path(tempfile.gettempdir()) / "space_robot_impedance"
    shared.mkdir(exist_ok=True)
    planted = shared / f"robot_description_{digest}.urdf"
    planted.write_text("<robot name='planted'/>")
    try:
        path = Path(urdf_file({"robot_description": text, "urdf_path": ""}))
        assert path.read_text() == text
        assert path != planted and path.parent != shared
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
        assert stat.S_IMODE(os.stat(path.parent).st_mode) == 0o700
        assert urdf_file({"robot_description": text, "urdf_path": ""}) == str(path)
        other = urdf_file({"robot_description": text + " ", "urdf_path": ""})
        assert other != str(path) and Path(other).read_text() == text + " "
    finally:
        planted.unlink()
