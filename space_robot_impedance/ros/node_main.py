"""The Jazzy ``main()`` idiom shared by the package's executables."""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from .params import ParameterError


def run_node(node_class, args: list[str] | None = None) -> int:
    """Init, spin, clean shutdown on SIGINT/SIGTERM (no traceback).

    A configuration error (a bad parameter, an unloadable URDF) is printed with the
    parameter and value it concerns, and the process exits with status 2.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except ParameterError as error:
        print(f"[{node_class.__name__}] configuration error: {error}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # SIGINT/SIGTERM shut the context down in the middle of a callback, whose next
        # publish then fails: that is the shutdown, not an error
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
