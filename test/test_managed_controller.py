"""The managed (lifecycle) controller over DDS, driven through its lifecycle_msgs services as
a lifecycle manager drives it: no command before it is active, the run starting at its
activation, none after its deactivation, commands again on a second activation, a failed
configure that leaves it unconfigured, and a shutdown that ends the process cleanly."""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from ros_harness import READER_QOS as QOS
from ros_harness import node_process, sim_and_controller, sim_status, spin_until
from std_msgs.msg import Float64MultiArray

from space_robot_impedance import topics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

MANAGED = "space_robot_impedance.ros.managed_controller"
SERVICE = f"/{topics.CONTROLLER_NODE}"
INACTIVE, ACTIVE = State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE


class Manager:
    """The lifecycle services of the controller, called from ``node``."""

    def __init__(self, node) -> None:
        self.node = node
        self.change = node.create_client(ChangeState, f"{SERVICE}/change_state")
        self.get = node.create_client(GetState, f"{SERVICE}/get_state")

    def ready(self, timeout: float) -> bool:
        return spin_until(
            self.node,
            lambda: self.change.service_is_ready() and self.get.service_is_ready(),
            timeout,
        )

    #: how long one call may wait for its answer: a request sent just as the service's
    #: endpoints match can lose its answer (rclpy's service_is_ready sees one side only)
    ATTEMPT = 5.0

    def state(self) -> int:
        """The controller's lifecycle state (asked again while an answer is lost)."""
        for _ in range(12):
            future = self.get.call_async(GetState.Request())
            if spin_until(self.node, future.done, self.ATTEMPT):
                return future.result().current_state.id
            self.get.remove_pending_request(future)
        raise AssertionError("no answer from the controller's get_state")

    def transition(self, transition_id: int, to_state: int | None) -> bool:
        """Whether the transition succeeded; an unanswered request is sent again unless the
        state shows it happened (``to_state``; None: a shutdown, whose process then ends)."""
        request = ChangeState.Request(transition=Transition(id=transition_id))
        for _ in range(12):
            future = self.change.call_async(request)
            if spin_until(self.node, future.done, self.ATTEMPT):
                return future.result().success
            self.change.remove_pending_request(future)
            if to_state is None or self.state() == to_state:
                return True
        raise AssertionError("no answer from the controller's change_state")


@pytest.mark.timeout(240)
def test_the_managed_controller_commands_only_while_active(node):
    commands: list[float] = []
    node.create_subscription(
        Float64MultiArray,
        topics.COMMANDS.name,
        lambda m: commands.append(int(m.layout.dim[0].label.partition("=")[2])),
        QOS,
    )
    controller_status: dict = {}
    node.create_subscription(
        DiagnosticArray,
        topics.DIAGNOSTICS.name,
        lambda m: controller_status.update(
            {s.name: s.message for s in m.status if topics.CONTROLLER_NODE in s.name}
        ),
        QOS,
    )
    status = sim_status(node)
    with sim_and_controller(node, controller=MANAGED) as (sim, ctl):
        manager = Manager(node)
        assert manager.ready(60.0), ctl.output()
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert manager.transition(Transition.TRANSITION_CONFIGURE, INACTIVE), ctl.output()
        assert manager.state() == INACTIVE
        # configured: telemetry publishers and diagnostics exist, the simulator sees no
        # controller and offers nothing
        assert spin_until(node, lambda: node.count_publishers(topics.POSE.name) == 1, 10.0)
        assert spin_until(node, lambda: controller_status, 10.0), ctl.output()
        assert "inactive" in next(iter(controller_status.values()))
        spin_until(node, lambda: False, 1.0)
        assert not commands and status.get("step", 0) == 0, (commands, status)

        assert manager.transition(Transition.TRANSITION_ACTIVATE, ACTIVE), ctl.output()
        assert spin_until(node, lambda: status.get("step", 0) >= 300, 60.0), sim.output()
        assert status["timeouts"] == 0 and commands[0] == 0, status  # state 0 answered

        assert manager.transition(Transition.TRANSITION_DEACTIVATE, INACTIVE), ctl.output()
        spin_until(node, lambda: False, 0.5)  # what was in flight
        stopped_at = len(commands)
        assert spin_until(node, lambda: status.get("timeouts", 0) >= 2, 30.0), sim.output()
        assert len(commands) == stopped_at, "a command after the deactivation"
        assert node.count_publishers(topics.COMMANDS.name) == 0

        assert manager.transition(Transition.TRANSITION_ACTIVATE, ACTIVE), ctl.output()
        assert spin_until(node, lambda: len(commands) >= stopped_at + 100, 60.0), sim.output()
        assert commands == sorted(set(commands)), "one answer per state, in order"

        assert manager.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN, None), ctl.output()
        ctl.process.wait(15.0)
        assert ctl.process.returncode == 0, ctl.output()
        assert "Traceback" not in ctl.output()


@pytest.mark.timeout(120)
def test_a_configure_it_cannot_use_fails_and_leaves_it_unconfigured(node):
    with node_process(MANAGED, "-p", "ee_frame:=tool0") as ctl:
        manager = Manager(node)
        assert manager.ready(60.0), ctl.output()
        assert not manager.transition(Transition.TRANSITION_CONFIGURE, INACTIVE)
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert spin_until(node, lambda: "no frame 'tool0'" in ctl.output(), 5.0), ctl.output()
        assert node.count_publishers(topics.POSE.name) == 0
        assert manager.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN, None)
        ctl.process.wait(15.0)
        assert ctl.process.returncode == 0 and "Traceback" not in ctl.output(), ctl.output()
