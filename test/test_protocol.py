"""The nodes' protocols as plain classes, without DDS: the simulator's command pairing
(tags, stale, timeouts, validation, counters) and the controller's stamp synchronizer."""

from __future__ import annotations

import numpy as np
import pytest

from sim_node.lockstep import CommandPairing
from space_robot_impedance.protocol import (
    ExactStampSync,
    command_label,
    parse_command_tag,
    split_ns,
    stamp_ns,
)

LIMIT = np.full(3, 10.0)


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock():
    return FakeClock()


@pytest.fixture
def pairing(clock):
    return CommandPairing(LIMIT, command_timeout=0.5, clock=clock)


def test_tag_round_trip_and_stamps():
    assert parse_command_tag(["x", command_label(1_234_000_000)]) == 1_234_000_000
    assert parse_command_tag(["answers_ns=12x"]) is None and parse_command_tag([]) is None
    sec, nanosec = split_ns(3_000_000_007)
    assert (sec, nanosec) == (3, 7)

    class Stamp:
        pass

    stamp = Stamp()
    stamp.sec, stamp.nanosec = sec, nanosec
    assert stamp_ns(stamp) == 3_000_000_007


def test_a_command_answers_only_its_state(pairing):
    tau, warning = pairing.on_command(np.ones(3), 5_000_000, waiting_ns=6_000_000)
    assert tau is None and warning is None and pairing.counters["stale_commands"] == 1
    assert not pairing.first_command_seen
    tau, warning = pairing.on_command(np.ones(3), 6_000_000, waiting_ns=6_000_000)
    np.testing.assert_array_equal(tau, np.ones(3))
    assert warning is None and pairing.first_command_seen
    tau, _ = pairing.on_command(
        2 * np.ones(3), None, waiting_ns=7_000_000
    )  # untagged: the pending state
    np.testing.assert_array_equal(tau, 2 * np.ones(3))


@pytest.mark.parametrize(
    "bad, why",
    [
        (np.ones(4), "4 values for 3 joints"),
        (np.array([1.0, np.nan, 0.0]), "NaN or inf"),
        (np.array([np.inf, 0.0, 0.0]), "NaN or inf"),
    ],
)
def test_a_bad_command_holds_the_last_valid_torque(pairing, bad, why):
    pairing.on_command(np.array([1.0, 2.0, 3.0]), 0, 0)
    tau, warning = pairing.on_command(bad, 1, 1)
    np.testing.assert_array_equal(tau, [1.0, 2.0, 3.0])
    assert why in warning and pairing.counters["rejected_commands"] == 1


def test_torques_beyond_the_limits_are_saturated_and_counted(pairing):
    tau, warning = pairing.on_command(np.array([50.0, -50.0, 1.0]), 0, 0)
    np.testing.assert_array_equal(tau, [10.0, -10.0, 1.0])
    assert "saturated" in warning and pairing.counters["saturated_commands"] == 1
    np.testing.assert_array_equal(pairing.latest_tau, [10.0, -10.0, 1.0])


def test_timeouts_only_after_the_first_command_and_per_published_state(pairing, clock):
    clock.now += 10.0
    assert not pairing.timed_out()  # nobody has answered yet: wait for a controller
    pairing.on_command(np.zeros(3), 0, 0)
    pairing.state_published()
    clock.now += 0.49
    assert not pairing.timed_out()
    clock.now += 0.02
    assert pairing.timed_out() and pairing.counters["timeouts"] == 1
    assert not pairing.timed_out()  # the deadline moved on with the zero-torque step
    clock.now += 0.51
    assert pairing.timed_out() and pairing.counters["timeouts"] == 2


def test_state_zero_is_offered_once_and_again_to_late_readers(pairing):
    assert not pairing.should_offer_first_state(readers=1, everyone_ready=False)
    assert pairing.should_offer_first_state(readers=1, everyone_ready=True)
    assert not pairing.should_offer_first_state(readers=1, everyone_ready=True)
    assert pairing.should_offer_first_state(readers=2, everyone_ready=True)
    pairing.on_command(np.zeros(3), 0, 0)
    assert not pairing.should_offer_first_state(readers=3, everyone_ready=True)
    pairing.reset()
    assert not pairing.first_command_seen and pairing.counters["stale_commands"] == 0
    np.testing.assert_array_equal(pairing.latest_tau, np.zeros(3))


def test_exact_sync_answers_a_complete_stamp_once():
    sync = ExactStampSync(stale_ns=100_000_000)
    sync.put("joints", 5_000_000, "j5")
    assert sync.ready(needs_wrench=False) == (None, [])
    sync.put("base", 5_000_000, "b5")
    assert sync.ready(needs_wrench=False) == (5_000_000, [])
    assert sync.ready(needs_wrench=True) == (None, [])  # the wrench of t = 5 ms is missing
    sync.put("wrench", 5_000_000, "w5")
    assert sync.ready(needs_wrench=True) == (5_000_000, [])
    assert sync.message("wrench") == "w5"
    sync.answered(5_000_000)
    assert sync.ready(needs_wrench=True) == (None, [])
    sync.put("joints", 6_000_000, "j6")
    assert sync.ready(needs_wrench=True) == (None, [])  # base and wrench of 6 ms on their way
    sync.put("joints", 200_000_000, "j200")
    t, lagging = sync.ready(needs_wrench=True)
    assert t is None and lagging == [5_000_000, 5_000_000]
    assert sync.went_back(1_000_000) and not sync.went_back(5_000_000)
    with pytest.raises(ValueError, match="input kind 'imu'"):
        sync.put("imu", 0, None)
