"""Small URDFs written on the fly for loader tests."""

from __future__ import annotations

import os


def _link(name: str, mass: float = 1.0, com: str = "0 0 0.1") -> str:
    return (
        f'<link name="{name}"><inertial><origin xyz="{com}" rpy="0.1 0.2 0.3"/>'
        f'<mass value="{mass}"/><inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0.002" '
        f'izz="0.04"/></inertial></link>'
    )


def _joint(
    name: str,
    parent: str,
    child: str,
    kind: str = "revolute",
    axis: str = "0 0 1",
    origin: str = 'xyz="0.1 0.05 0.3" rpy="0.3 -0.2 0.5"',
) -> str:
    limit = (
        '<limit lower="-2" upper="2" velocity="1" effort="10"/>'
        if kind in ("revolute", "prismatic")
        else '<limit velocity="1" effort="10"/>'
    )
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin {origin}/><axis xyz="{axis}"/>{limit}</joint>'
    )


def skewed_arm() -> str:
    """A 6-joint arm with rotated joint frames, an unaligned axis and a continuous joint."""
    return (
        '<robot name="skewed">'
        + _link("base", 50.0, "0.05 -0.02 0.01")
        + _joint("a", "base", "l1", axis="0 0.6 0.8")
        + _link("l1")
        + _joint("b", "l1", "l2", axis="1 0 0")
        + _link("l2")
        + _joint("c", "l2", "l3", kind="continuous", axis="0 1 0")
        + _link("l3")
        + _joint("d", "l3", "l4", axis="0 0 1")
        + _link("l4")
        + _joint("e", "l4", "l5", axis="0.8 0 0.6")
        + _link("l5")
        + _joint("f", "l5", "l6", axis="0 1 0")
        + _link("l6")
        + '<joint name="tool" type="fixed"><parent link="l6"/><child link="ee"/>'
        '<origin xyz="0 0.02 0.15" rpy="0 0.4 0"/></joint><link name="ee"/></robot>'
    )


def branching() -> str:
    return (
        '<robot name="two_arms">'
        + _link("base", 50.0)
        + _joint("a", "base", "l1")
        + _link("l1")
        + _joint("b", "l1", "ee")
        + _link("ee")
        + _joint("c", "base", "m1")
        + _link("m1")
        + "</robot>"
    )


def zero_mass_link() -> str:
    return (
        '<robot name="ghost">'
        + _link("base", 50.0)
        + _joint("a", "base", "l1")
        + '<link name="l1"/>'
        + _joint("b", "l1", "ee")
        + _link("ee")
        + "</robot>"
    )


def prismatic() -> str:
    return (
        '<robot name="slider">'
        + _link("base", 50.0)
        + _joint("a", "base", "l1", kind="prismatic")
        + _link("l1")
        + _joint("b", "l1", "ee")
        + _link("ee")
        + "</robot>"
    )


def ee_mid_chain() -> str:
    return (
        '<robot name="mid">'
        + _link("base", 50.0)
        + _joint("a", "base", "ee")
        + _link("ee")
        + _joint("b", "ee", "l2")
        + _link("l2")
        + "</robot>"
    )


def write(tmp_path, text: str, name: str = "robot.urdf") -> str:
    path = os.path.join(tmp_path, name)
    with open(path, "w") as handle:
        handle.write(text)
    return path
