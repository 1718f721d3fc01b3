"""The ``free_floating_sim`` node: the plant of :mod:`space_robot_impedance.core.plant` on
the ROS graph, with its lock-step command protocol (:mod:`sim_node.lockstep`).

Nothing in ``space_robot_impedance`` imports this package; the plant itself is core.
"""

from space_robot_impedance.core.plant import FreeFloatingPlant, PlantDiverged
from space_robot_impedance.core.sensor import SensorModel

__all__ = ["FreeFloatingPlant", "PlantDiverged", "SensorModel"]
