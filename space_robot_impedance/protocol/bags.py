"""What the package's bags say of themselves, without the core: the recorder and
``bag_reindex`` need only this."""

from __future__ import annotations

from pathlib import Path

#: the distribution a bag's ``metadata.yaml`` names, as rosbag2 Jazzy writes it
ROS_DISTRO = "jazzy"


def mark_jazzy(bag: Path) -> None:
    """Name the distribution in a bag's ``metadata.yaml`` as rosbag2 Jazzy does (rosbags
    writes ``ros_distro: rosbags``); the rest of the file is what ``ros2 bag`` reads already."""
    metadata = Path(bag) / "metadata.yaml"
    text = metadata.read_text()
    metadata.write_text(text.replace("ros_distro: rosbags", f"ros_distro: {ROS_DISTRO}", 1))
