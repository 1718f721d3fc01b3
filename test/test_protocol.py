"""The nodes' protocols as plain classes, without DDS: the simulator's command pairing
(tags, stale, timeouts, validation, counters) and the controller's stamp synchronizer."""

from __future__ import annotations

import numpy as np
import pytest

from sim_node.lockstep import MAX_REOFFERS, CommandPairing, Overdue
from space_robot_impedance.protocol.stamps import (
    command_label,
    parse_command_tag,
    split_ns,
    stamp_ns,
)
from space_robot_impedance.protocol.sync import ExactStampSync, LatestSync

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
    return CommandPairing(LIMIT, command_timeout=0.5, max_command_age_ns=10_000_000, clock=clock)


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
    # untagged (or a malformed tag, which reads as none): nobody's answer, never a step
    tau, warning = pairing.on_command(2 * np.ones(3), None, waiting_ns=7_000_000)
    assert tau is None and "without an answers_ns tag" in warning
    tau, _ = pairing.on_command(np.full(3, np.nan), None, waiting_ns=7_000_000)
    assert tau is None and pairing.counters["foreign_commands"] == 2
    assert pairing.counters["rejected_commands"] == 0  # not even looked at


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


def _not_asked() -> bool:
    raise AssertionError("the graph was queried for an answer not yet late")


def _matched() -> bool:
    return True


def _died() -> bool:
    return False


def test_lockstep_waits_for_a_matched_controller_and_steps_without_one_only(pairing, clock):
    clock.now += 10.0
    assert pairing.overdue(controller_matched=_not_asked) is Overdue.WAIT  # no command ever
    pairing.on_command(np.zeros(3), 0, 0)
    pairing.state_published()
    warned_at = []
    for _ in range(790):  # 7.9 s of a controller that is alive but does not answer
        clock.now += 0.01
        if pairing.overdue(controller_matched=_matched) is Overdue.WARN:
            warned_at.append(round(clock.now - 110.0, 2))
    # warnings after 0.5, 1, 2, 4 s: back-off; never a zero-torque step
    assert warned_at == [0.5, 1.0, 2.0, 4.0], warned_at
    assert pairing.counters["late_answers"] == 4 and pairing.counters["timeouts"] == 0
    pairing.state_published()
    for _ in range(49):  # the watchdog ticks: not late yet
        clock.now += 0.01
        assert pairing.overdue(controller_matched=_not_asked) is Overdue.WAIT
    clock.now += 0.02
    assert pairing.overdue(controller_matched=_died) is Overdue.ZERO_TORQUE  # it died
    assert pairing.counters["timeouts"] == 1
    assert pairing.overdue(controller_matched=_died) is Overdue.WAIT  # the deadline moved on


def test_a_late_answer_is_offered_again_a_bounded_number_of_times(pairing, clock):
    """Each warning re-offers the state (the controller may have lost it to a stray input);
    after MAX_REOFFERS the run is stalled, said once, and it still waits."""
    pairing.on_command(np.zeros(3), 0, 0)
    pairing.state_published()
    actions = {}
    for _ in range(6000):  # 60 s of silence
        clock.now += 0.01
        action = pairing.overdue(controller_matched=_matched)
        if action is not Overdue.WAIT:
            actions[round(clock.now - 100.0, 2)] = action
    assert actions == {
        **{t: Overdue.WARN for t in (0.5, 1.0, 2.0, 4.0, 8.0, 16.0)},
        32.0: Overdue.STALLED,
    }, actions
    assert MAX_REOFFERS == 6 and pairing.counters["late_answers"] == MAX_REOFFERS
    assert pairing.stalled and pairing.waited() == pytest.approx(60.0)
    pairing.on_command(np.ones(3), 0, 0)  # the answer comes at last: the run goes on
    pairing.state_published()
    assert not pairing.stalled and pairing.waited() == 0.0


def test_a_second_answer_to_a_state_offered_again_is_expected(pairing):
    pairing.on_command(np.ones(3), 0, waiting_ns=0)
    pairing.offered_again(0)  # its answer was late: the state went out twice
    pairing.stepped(0)
    tau, warning = pairing.on_command(np.ones(3), 0, waiting_ns=1_000_000)
    assert tau is None and warning is None
    assert pairing.counters["duplicate_answers"] == 0 and pairing.counters["stale_commands"] == 1


def test_a_simulator_stopped_right_after_publishing_counts_no_late_answer(pairing, clock):
    pairing.on_command(np.zeros(3), 0, 0)
    pairing.state_published()
    clock.now += 5.0  # SIGSTOP before the watchdog's first look at this wait
    assert pairing.overdue(controller_matched=_died) is Overdue.WAIT
    assert pairing.counters["late_answers"] == pairing.counters["timeouts"] == 0
    assert pairing.waited() < 0.5


def test_a_simulator_that_did_not_run_counts_no_late_answer(pairing, clock):
    """SIGSTOP of the simulator for 5 s: its watchdog does not tick meanwhile, and on SIGCONT
    the answer may still be queued behind the first tick. That time is nobody's lateness:
    no warning, no zero-torque step; a controller that is late after it still is."""
    pairing.on_command(np.zeros(3), 0, 0)
    pairing.state_published()
    clock.now += 0.01
    assert pairing.overdue(controller_matched=_not_asked) is Overdue.WAIT
    clock.now += 5.0  # stopped
    assert pairing.overdue(controller_matched=_died) is Overdue.WAIT
    assert pairing.counters["late_answers"] == pairing.counters["timeouts"] == 0
    for _ in range(60):  # running again, and the answer does not come
        clock.now += 0.01
        action = pairing.overdue(controller_matched=_matched)
    assert action is Overdue.WAIT and pairing.counters["late_answers"] == 1


def test_state_zero_is_offered_once_and_again_only_while_unanswered(pairing, clock):
    assert not pairing.should_offer_first_state(readers=1, everyone_ready=False)
    assert not pairing.should_offer_first_state(readers=1, everyone_ready=True)  # settling
    clock.now += 0.31
    assert pairing.should_offer_first_state(readers=1, everyone_ready=True)
    pairing.state_published()
    assert not pairing.should_offer_first_state(readers=1, everyone_ready=True)
    # a reader matching later is not a reason: a recording would get state 0 twice
    assert not pairing.should_offer_first_state(readers=2, everyone_ready=True)
    clock.now += 4.9
    assert not pairing.should_offer_first_state(readers=2, everyone_ready=True)
    clock.now += 0.2  # nobody answered for 10 timeouts: offer it again (a controller missed it)
    assert pairing.should_offer_first_state(readers=2, everyone_ready=True)
    pairing.on_command(np.zeros(3), 0, 0)
    clock.now += 1.0
    assert not pairing.should_offer_first_state(readers=3, everyone_ready=True)
    pairing.reset()
    assert not pairing.first_command_seen and pairing.counters["stale_commands"] == 0
    np.testing.assert_array_equal(pairing.latest_tau, np.zeros(3))


def test_a_second_answer_to_the_same_state_is_flagged(pairing):
    tau, _ = pairing.on_command(np.ones(3), 0, waiting_ns=0)
    pairing.stepped(0)
    tau, warning = pairing.on_command(np.ones(3), 0, waiting_ns=1_000_000)
    assert tau is None and "more than one controller" in warning
    assert pairing.counters["duplicate_answers"] == 1 and pairing.counters["stale_commands"] == 1


def test_an_answer_to_a_state_never_published_is_another_plant_until_the_first_step(pairing):
    """Before its first step a simulator has published only the awaited state: an answer to
    any other stamp follows another plant. After a step (and after a reset: in-flight
    answers to the states before it) such an answer is merely stale."""
    assert pairing.answers_another_plant(5_123_000_000, 0)
    assert not pairing.answers_another_plant(0, 0) and not pairing.answers_another_plant(None, 0)
    tau, _ = pairing.on_command(np.zeros(3), 0, 0)
    pairing.stepped(0)
    assert tau is not None and not pairing.answers_another_plant(5_123_000_000, 1_000_000)
    pairing.reset()
    assert not pairing.answers_another_plant(5_123_000_000, 0)


def test_free_running_applies_the_newest_fresh_command(pairing):
    np.testing.assert_array_equal(pairing.free_running_torque(0), np.zeros(3))
    assert pairing.counters["unanswered_steps"] == 1
    pairing.on_free_running_command(np.ones(3), 1_000_000, sim_ns=2_000_000)  # 1 ms old: applied
    np.testing.assert_array_equal(pairing.free_running_torque(2_000_000), np.ones(3))
    pairing.on_free_running_command(2 * np.ones(3), 500_000, sim_ns=3_000_000)  # older tag
    np.testing.assert_array_equal(pairing.free_running_torque(3_000_000), np.ones(3))
    pairing.on_free_running_command(3 * np.ones(3), 2_000_000, sim_ns=15_000_000)  # 13 ms old
    assert pairing.counters["stale_commands"] == 2
    np.testing.assert_array_equal(pairing.free_running_torque(11_000_000), np.ones(3))  # held
    np.testing.assert_array_equal(pairing.free_running_torque(11_000_001), np.zeros(3))  # too old
    pairing.on_free_running_command(np.array([np.nan, 0.0, 0.0]), 12_000_000, sim_ns=12_000_000)
    np.testing.assert_array_equal(pairing.free_running_torque(12_000_000), np.zeros(3))
    assert pairing.counters["rejected_commands"] == 1  # and it refreshed nothing
    pairing.on_free_running_command(4 * np.ones(3), None, sim_ns=20_000_000)  # untagged: now
    np.testing.assert_array_equal(pairing.free_running_torque(20_000_000), 4 * np.ones(3))


def test_exact_sync_answers_a_complete_stamp_once():
    sync = ExactStampSync(stale_ns=100_000_000)
    sync.put("joints", 5_000_000, "j5")
    assert sync.ready(needs_wrench=False) == (None, [])
    sync.put("base", 5_000_000, "b5")
    assert sync.ready(needs_wrench=False) == (5_000_000, [])
    assert sync.ready(needs_wrench=True) == (None, [])  # the wrench of t = 5 ms is missing
    sync.put("wrench", 5_000_000, "w5")
    assert sync.ready(needs_wrench=True) == (5_000_000, [])
    assert sync.message("wrench") == "w5" and not sync.repeat
    sync.answered(5_000_000)
    assert sync.ready(needs_wrench=True) == (None, [])  # answered once
    sync.put("joints", 5_000_000, "j5")  # one topic repeats it (a stray copy): no answer
    assert sync.ready(needs_wrench=True) == (None, [])
    sync.put("base", 5_000_000, "b5")
    sync.put("wrench", 5_000_000, "w5")  # the whole state offered again: the same answer
    assert sync.ready(needs_wrench=True) == (5_000_000, []) and sync.repeat
    sync.answered(5_000_000)
    sync.put("joints", 6_000_000, "j6")
    assert sync.ready(needs_wrench=True) == (None, [])  # base and wrench of 6 ms on their way
    sync.put("joints", 200_000_000, "j200")
    t, lagging = sync.ready(needs_wrench=True)
    assert t is None and lagging == [5_000_000, 5_000_000]
    assert sync.went_back(1_000_000) and not sync.went_back(5_000_000)
    with pytest.raises(ValueError, match="input kind 'imu'"):
        sync.put("imu", 0, None)


def test_a_cleared_sync_answers_only_what_comes_after():
    """clear() (a managed controller's activation): nothing taken before is answered, and
    the last answered state no longer bounds the stamps (the plant ran on meanwhile)."""
    sync = ExactStampSync(stale_ns=100_000_000, max_jump_ns=1_000_000_000)
    sync.put("joints", 5_000_000, "j5")
    sync.answered(4_000_000)
    sync.clear()
    sync.put("base", 5_000_000, "b5")
    assert sync.ready(needs_wrench=False) == (None, [])  # j5 came before the clear
    assert sync.latest == dict.fromkeys(sync.KINDS) | {"base": (5_000_000, "b5")}
    assert sync.put("joints", 9_000_000_000, "j9000") is None  # no jump bound: none answered
    sync.put("base", 9_000_000_000, "b9000")
    assert sync.ready(needs_wrench=False) == (9_000_000_000, [])


def test_exact_sync_keeps_the_awaited_state_whatever_else_comes():
    """A stray message of another stamp, far ahead, or different at the same stamp never
    displaces the sample the simulator waits on; a flood of old copies neither."""
    ms = 1_000_000
    sync = ExactStampSync(stale_ns=100 * ms, max_jump_ns=10_000 * ms)
    for kind in ExactStampSync.KINDS:
        sync.put(kind, 4 * ms, f"{kind}4")
    assert sync.ready(needs_wrench=True) == (4 * ms, [])
    sync.answered(4 * ms)
    sync.put("joints", 5 * ms, np.array([1.0, 2.0]))
    far = sync.put("joints", 10**15, "a state 1e6 s ahead")
    assert "beyond max_stamp_jump" in far
    sync.put("base", 5 * ms, "base5")
    assert sync.put("base", 5 * ms, "base5") is None  # the same again: fine
    other = sync.put("joints", 5 * ms, np.array([1.0, 2.5]))  # a second plant's, or a stray
    assert "a different joints sample for t = 0.005 s" in other and 5 * ms not in sync.entries
    sync.put("joints", 5 * ms, np.array([1.0, 2.0]))  # the state offered again
    for k in range(100):  # copies of old states, and strays a little ahead
        sync.put("joints", (k % 4) * ms, f"old{k}")
        sync.put("wrench", (50 + k) * ms, f"ahead{k}")
    sync.put("base", 5 * ms, "base5")
    sync.put("wrench", 5 * ms, "wrench5")
    assert sync.ready(needs_wrench=True) == (5 * ms, [])
    np.testing.assert_array_equal(sync.message("joints"), [1.0, 2.0])
    assert sync.message("wrench") == "wrench5" and len(sync.entries) <= sync.DEPTH
    sync.answered(5 * ms)
    # a reset: the whole state 0 again, older than the answered one, is answered
    for kind in ExactStampSync.KINDS:
        sync.put(kind, 0, f"{kind}0")
    assert sync.ready(needs_wrench=True) == (0, []) and not sync.repeat
    sync.refused(0)  # the law refused it: gone, tried again only if offered again
    assert sync.ready(needs_wrench=True) == (None, [])
    sync.resync()  # a plant that ran on: the far stamp is taken now
    assert sync.ready(needs_wrench=True) == (None, [])  # the state kept is not answered again
    assert sync.put("joints", 10**15, "far") is None


def test_latest_sync_uses_the_newest_of_each_input_within_its_age():
    """Separate sources at their own rates: joints at 1 kHz, odometry at 100 Hz, the wrench at
    500 Hz; each input is judged by its own age on the node's clock."""
    ms = 1_000_000
    sync = LatestSync({"joints": 5 * ms, "base": 50 * ms, "wrench": 10 * ms})
    sync.put("joints", 100 * ms, "j100")
    assert sync.ready(needs_wrench=False, now_ns=101 * ms) == (None, [])  # no odometry yet
    sync.put("base", 90 * ms, "b90")  # 11 ms old: fine for a 100 Hz source
    assert sync.ready(needs_wrench=False, now_ns=101 * ms) == (100 * ms, [])
    assert sync.ready(needs_wrench=True, now_ns=101 * ms) == (None, [])
    sync.put("wrench", 98 * ms, "w98")
    assert sync.ready(needs_wrench=True, now_ns=101 * ms) == (100 * ms, [])
    sync.answered(100 * ms)
    # the same joint state serves the next period while it is fresh, never as a repeat
    assert sync.ready(needs_wrench=True, now_ns=102 * ms) == (100 * ms, []) and not sync.repeat
    # each bound on its own: the joints go stale first, then the wrench, then the odometry
    assert sync.ready(needs_wrench=True, now_ns=106 * ms) == (None, [100 * ms])
    sync.put("joints", 106 * ms, "j106")
    assert sync.ready(needs_wrench=True, now_ns=109 * ms) == (None, [98 * ms])
    assert sync.ready(needs_wrench=False, now_ns=109 * ms) == (106 * ms, [])
    assert sync.ready(needs_wrench=False, now_ns=141 * ms) == (None, [106 * ms, 90 * ms])
    assert sync.went_back(50 * ms) and not sync.went_back(100 * ms)
    with pytest.raises(ValueError, match="max_age for \\['wrench'\\] missing"):
        LatestSync({"joints": 1, "base": 1})


def test_a_state_is_published_again_to_a_reader_that_joined_after_it(pairing, clock):
    pairing.state_published(readers=2)
    assert not pairing.should_publish_again(2)
    assert not pairing.should_publish_again(1)  # the old controller went away
    assert not pairing.should_publish_again(2)  # and a new one came: it never saw the state,
    clock.now += 0.31  # once its discovery has settled
    assert pairing.should_publish_again(2)
    assert not pairing.should_publish_again(2)
