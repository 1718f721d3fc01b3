"""Where the package's data files are: the ament share directory, or the source tree."""

from __future__ import annotations

import os
from collections.abc import Mapping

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


#: Fast DDS (Jazzy's default RMW) takes its default QoS profiles from this file: ROS sets the
#: QoS it knows, the file the rest.
PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: The package's profile: reliable writers announce what they sent every 0.1 s, not 3 s.
FASTDDS_PROFILE = "fastdds.xml"
#: bag_recorder's drain_time when every writer has that profile: five announcements.
PROFILE_DRAIN_TIME = 0.5


#: The recorder's transport, UDP: over shared memory Fast DDS (2.14) takes a reader whose
#: process stops for more than a second (its SHM ``healthy_check_timeout_ms``) for a dead one,
#: removes its port and never sends to it again, so a recorder stopped for 4 s lost the rest of
#: its run; over UDP what it missed is resent (reliable) once it runs again. A longer health
#: timeout instead breaks a restarted recorder (its successor gets nothing). The cost:
#: lock-step with the recorder about 7 % slower.
RECORDER_TRANSPORT = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}


def recorder_environment(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` for a recorder: :data:`RECORDER_TRANSPORT` unless ``env`` names a transport."""
    return {**RECORDER_TRANSPORT, **env}


def profiles_file(env: Mapping[str, str]) -> str:
    """The Fast DDS profiles file of the nodes a tool starts: the one ``env`` names, else the
    package's."""
    return env.get(PROFILES_VARIABLE, config_path(FASTDDS_PROFILE))


def dds_environment(env: Mapping[str, str]) -> tuple[dict[str, str], float | None]:
    """``env`` for the nodes a tool starts, with :func:`profiles_file`; and the recorder's
    ``drain_time`` that goes with the profile in effect (None: not the package's, whose
    heartbeat is not known here)."""
    env = {**env, PROFILES_VARIABLE: profiles_file(env)}
    ours = env[PROFILES_VARIABLE] == config_path(FASTDDS_PROFILE)
    return env, PROFILE_DRAIN_TIME if ours else None
