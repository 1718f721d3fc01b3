"""``impedance_controller_managed``: the impedance controller as a managed (lifecycle) node,
as ros2_control's controllers and Nav2's servers are managed (``rclpy.lifecycle``, the
``lifecycle_msgs`` services ``~/change_state``, ``~/get_state``, ...).

* construction (unconfigured): the parameters are declared and checked (a bad value exits 2,
  as the plain node does); nothing else exists yet.
* ``configure``: the parameters' current values are read, the URDF loaded, the model, the
  plan, the nominal prediction and the estimator built, the inputs subscribed and the
  telemetry and ``/diagnostics`` published. A configuration it cannot use fails the
  transition (the reason in the log) and leaves it unconfigured.
* ``activate``: the command publisher opens, and only inputs that come from then on are
  answered (none held from before). A lock-step simulator offers its state once it sees the
  publisher, so a run starts, or goes on, at the activation.
* ``deactivate``: the command publisher closes; the inputs are still taken and checked. The
  simulator sees no controller and does what it does with none (lock-step: zero torque after
  ``command_timeout``, counted as ``timeouts``).
* ``cleanup``: everything ``configure`` made is destroyed; ``shutdown``: the same, and the
  process exits (status 0).

The plain ``impedance_controller`` stays the default: it is this node configured and
activated at construction.
"""

from __future__ import annotations

import sys

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.publisher import Publisher
from rclpy.service import Service
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from ..params.schema import ParameterError
from .impedance_controller import ImpedanceControllerBase
from .node_main import run_node


class ManagedImpedanceControllerNode(ImpedanceControllerBase, LifecycleNode):
    """The controller as a lifecycle node. ``**kwargs`` go to ``rclpy.node.Node``."""

    EXECUTABLE = "impedance_controller_managed"

    def __init__(self, **kwargs) -> None:
        LifecycleNode.__init__(self, self.NODE_NAME, **kwargs)
        self._declare()
        self._made: set = set()  # what configure created, for cleanup
        self.done = False

    def _entities(self) -> set:
        return {*self.publishers, *self.subscriptions, *self.timers, *self.services}

    def _destroy_made(self) -> None:
        destroy = (
            (Publisher, self.destroy_publisher),
            (Subscription, self.destroy_subscription),
            (Timer, self.destroy_timer),
            (Service, self.destroy_service),
        )
        for entity in self._made:
            next(method for kind, method in destroy if isinstance(entity, kind))(entity)
        self._made = set()
        if getattr(self, "controller", None) is not None:
            self.controller.estimator.close()  # its worker, if it has one
        self.config = None

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        before = self._entities()
        try:
            self._configure()
        except ParameterError as error:
            self._made = self._entities() - before
            self._destroy_made()
            self.get_logger().error(f"configure failed: {error}")
            return TransitionCallbackReturn.FAILURE
        self._made = self._entities() - before
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._start_commanding()
        self.get_logger().info("active: answering the states that come from now on")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_commanding()
        self.get_logger().info("inactive: no command is published")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_commanding()
        self._destroy_made()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_commanding()
        self._destroy_made()
        self.done = True  # run_node ends the process once the transition is answered
        return TransitionCallbackReturn.SUCCESS


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(ManagedImpedanceControllerNode, args))


if __name__ == "__main__":
    main()
