"""Where the package's data files are: the ament share directory, or the source tree."""

from __future__ import annotations

import os

PACKAGE = "space_robot_impedance"
_SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def share_directory() -> str:
    """``get_package_share_directory`` when the package is installed in an ament prefix
    (colcon, a ROS install); the source checkout otherwise (a venv with ``pip install -e``)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            return get_package_share_directory(PACKAGE)
        except (PackageNotFoundError, OSError):  # not in an ament prefix
            pass
    except ImportError:
        pass
    return _SOURCE_ROOT


def config_path(name: str) -> str:
    """Absolute path of ``config/<name>``; a relative or absolute path given by the user is
    returned unchanged when it exists."""
    if os.path.exists(name):
        return os.path.abspath(name)
    return os.path.join(share_directory(), "config", name)


def default_urdf() -> str:
    return config_path("chaser.urdf")
