"""The RViz config and the Foxglove layout in config/viewers/ name only the package's topics,
each display with the message type the topic carries, and each plotted path a field of it: a
renamed topic or field breaks this test, not a user's view."""

from __future__ import annotations

import json
from pathlib import Path

import yaml
from rosbags.typesys import Stores, get_typestore

from space_robot_impedance import topics

VIEWERS = Path(__file__).resolve().parents[1] / "config" / "viewers"
PACKAGE_TOPICS = {
    value.name: value.type for value in vars(topics).values() if isinstance(value, topics.Topic)
}
#: the message type each RViz display of the config subscribes to
RVIZ_DISPLAY_TYPES = {
    "rviz_default_plugins/RobotModel": "std_msgs/msg/String",
    "rviz_default_plugins/MarkerArray": "visualization_msgs/msg/MarkerArray",
    "rviz_default_plugins/Wrench": "geometry_msgs/msg/WrenchStamped",
    "rviz_default_plugins/Pose": "geometry_msgs/msg/PoseStamped",
    "rviz_default_plugins/Odometry": "nav_msgs/msg/Odometry",
}


def _field_type(typestore, type_name: str, fields: list[str]) -> str:
    """The type at ``fields`` below ``type_name`` (a nested name, or a base type's name)."""
    for field in fields:
        definitions = dict(typestore.fielddefs[type_name][1])
        assert field in definitions, f"{type_name} has no field {field!r}"
        kind, sub = definitions[field]
        type_name = sub if isinstance(sub, str) else sub[0]
    return type_name


def test_the_rviz_displays_subscribe_to_package_topics_of_their_type():
    config = yaml.safe_load((VIEWERS / "space_robot_impedance.rviz").read_text())
    displays = config["Visualization Manager"]["Displays"]
    subscribed = {}
    for display in displays:
        source = display.get("Topic") or display.get("Description Topic")
        if source is None:
            continue
        subscribed[source["Value"]] = display["Class"]
        assert PACKAGE_TOPICS.get(source["Value"]) == RVIZ_DISPLAY_TYPES[display["Class"]], display
    assert {"/robot_description", "/free_floating_sim/markers", "/ft_sensor/wrench"} <= set(
        subscribed
    )
    assert config["Visualization Manager"]["Global Options"]["Fixed Frame"] == "world"


def test_the_foxglove_layout_plots_fields_of_package_topics():
    layout = json.loads((VIEWERS / "space_robot_impedance.foxglove.json").read_text())
    typestore = get_typestore(Stores.ROS2_JAZZY)
    paths = []
    for panel in layout["configById"].values():
        paths += [path["value"] for path in panel.get("paths", [])]
        paths += [panel[key] for key in ("topicPath", "topicToRender") if key in panel]
        paths += list(panel.get("topics", {}))
    assert len(paths) > 20
    for path in paths:
        topic, *fields = path.split(".")
        assert topic in PACKAGE_TOPICS, path
        leaf = _field_type(typestore, PACKAGE_TOPICS[topic], fields)
        if fields:
            assert leaf in ("float64", "string"), (path, leaf)
    shown = {path.split(".")[0] for path in paths}
    assert {"/impedance/twist", "/free_floating_sim/status", "/diagnostics"} <= shown
    # every panel of the layout is placed
    placed = json.dumps(layout["layout"])
    assert all(panel in placed for panel in layout["configById"]), layout["layout"]
