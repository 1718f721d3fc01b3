"""Fixtures, and the ``ros`` marker's collection rule: modules marked ``ros`` at module
level are skipped where rclpy is not installed, so ``pytest -m "not ros"`` runs the core
in a bare venv."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from helpers import CHASER_URDF

from space_robot_impedance.core.model import FreeFloatingRobot

ROS_AVAILABLE = importlib.util.find_spec("rclpy") is not None


def pytest_ignore_collect(collection_path: Path, config) -> bool | None:
    if ROS_AVAILABLE or collection_path.suffix != ".py":
        return None
    lines = collection_path.read_text().splitlines()
    return (
        any(line.startswith("pytestmark") and "pytest.mark.ros" in line for line in lines) or None
    )


@pytest.fixture(scope="session")
def robot() -> FreeFloatingRobot:
    return FreeFloatingRobot.from_urdf(CHASER_URDF)


@pytest.fixture(scope="module")
def ros():
    """rclpy initialized for one test module."""
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def node(ros, request):
    """A node of this test only, named after its module: no subscription of another test
    slows it down."""
    import rclpy

    made = rclpy.create_node(request.module.__name__.rpartition(".")[2])
    yield made
    made.destroy_node()
