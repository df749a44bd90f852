"""Receiver state per message, driven by injected time."""

from __future__ import annotations

import pytest

from hevhil.protocol.receiver import CounterCheck, MessageState

T = 2_000_000  # ns: a 2 ms cyclic message
MODULO = 16  # a 4-bit alive counter, as the DBC's


def streaming(frames: int, start_counter: int = 0) -> MessageState:
    """A state that has seen `frames` in-sequence frames at t = 0, T, 2T, ..."""
    state = MessageState("M", T, MODULO)
    for k in range(frames):
        state.on_frame((start_counter + k) % 16, k * T)
    return state


def test_stopped_stream_trips_the_timeout_between_2_5_and_4_cycles() -> None:
    state = streaming(10)
    last = 9 * T
    assert state.valid(last + int(2.5 * T))
    assert not state.valid(last + 4 * T)
    assert state.counts["timeout"] == 1
    assert state.age_ns(last + 4 * T) == 4 * T


def test_one_dropped_frame_does_not_time_out() -> None:
    state = streaming(10)
    assert state.on_frame(11, 11 * T) is CounterCheck.LOST  # counter 10 never came
    assert state.valid(11 * T) and state.counts["timeout"] == 0
    assert state.counts["frames_lost"] == 1


def test_replayed_frame_is_repeated_and_not_used() -> None:
    state = streaming(5)
    assert state.on_frame(4, 5 * T) is CounterCheck.REPEATED
    assert not CounterCheck.REPEATED.used
    assert state.counts["repeated"] == 1


def test_stuck_counter_longer_than_the_timeout_is_a_loss() -> None:
    state = streaming(5)
    for k in range(5, 10):  # the sender keeps sending, but its counter is stuck at 4
        assert state.on_frame(4, k * T) is CounterCheck.REPEATED
    assert not state.valid(9 * T)
    assert state.counts["timeout"] == 1


@pytest.mark.parametrize("delta", [2, 3])
def test_small_jump_is_frames_lost_but_used(delta: int) -> None:
    state = streaming(5)
    outcome = state.on_frame((4 + delta) % 16, 6 * T)
    assert outcome is CounterCheck.LOST and outcome.used
    assert state.valid(6 * T)
    assert state.counts["frames_lost"] == delta - 1


@pytest.mark.parametrize("delta", [4, 7, 15])
def test_larger_jump_is_wrong_sequence_and_needs_recovery(delta: int) -> None:
    state = streaming(5)
    assert state.on_frame((4 + delta) % 16, 5 * T) is CounterCheck.WRONG_SEQUENCE
    assert not state.valid(5 * T)
    counter = (4 + delta) % 16
    for k in range(1, 3):
        state.on_frame((counter + k) % 16, (5 + k) * T)
        assert not state.valid((5 + k) * T), f"valid after only {k} good frames"
    state.on_frame((counter + 3) % 16, 8 * T)
    assert state.valid(8 * T) and state.counts["recovered"] == 1


def test_wrap_from_15_to_0_is_ok() -> None:
    state = streaming(16)  # counters 0..15
    assert state.on_frame(0, 16 * T) is CounterCheck.OK
    assert state.counts["wrong_sequence"] == 0 and state.valid(16 * T)


def test_recovery_after_timeout_needs_three_consecutive_good_frames() -> None:
    state = streaming(5)
    assert not state.valid(20 * T)
    state.on_frame(5, 21 * T)
    state.on_frame(6, 22 * T)
    state.on_reject("crc", 22 * T + T // 2)  # a bad frame restarts the count
    state.on_frame(7, 23 * T)
    state.on_frame(8, 24 * T)
    assert not state.valid(24 * T)
    state.on_frame(9, 25 * T)
    assert state.valid(25 * T)


def test_a_rejected_frame_alone_keeps_fresh_data_valid() -> None:
    state = streaming(5)
    state.on_reject("crc", 5 * T)
    assert state.valid(5 * T) and state.counts["crc"] == 1


def test_start_up_allows_a_longer_first_timeout() -> None:
    state = MessageState("M", T, MODULO, start_ns=0)
    assert not state.valid(5 * T)  # no data yet: never valid
    assert state.counts["timeout"] == 0  # ... but not a timeout within the start-up allowance
    assert not state.valid(11 * T) and state.counts["timeout"] == 1
    # A peer that starts late must then recover like after any other timeout.
    for k in range(3):
        state.on_frame(k, (12 + k) * T)
    assert state.valid(14 * T)


def test_first_frame_in_time_is_valid_at_once() -> None:
    state = MessageState("M", T, MODULO, start_ns=0)
    assert state.on_frame(9, 3 * T) is CounterCheck.INITIAL
    assert state.valid(3 * T)


def test_frame_delayed_by_1_5_cycles_is_a_sequence_error_and_its_age_is_measured() -> None:
    state = streaming(5)  # counters 0..4, last at 4T
    state.on_frame(6, 6 * T)  # frame 5 is late: 6 overtakes it
    assert state.on_frame(5, int(6.5 * T)) is CounterCheck.WRONG_SEQUENCE
    assert state.counts["lost"] == 1 and state.counts["wrong_sequence"] == 1
    assert state.max_gap_ns == 2 * T  # the hole the late frame left


def test_two_swapped_frames_are_sequence_errors() -> None:
    state = streaming(5)
    outcomes = [state.on_frame(c, k * T) for k, c in ((5, 6), (6, 5), (7, 7))]
    assert outcomes[0] is CounterCheck.LOST
    assert outcomes[1] is CounterCheck.WRONG_SEQUENCE
    assert state.counts["wrong_sequence"] == 1


def test_summary_reports_counts_and_validity() -> None:
    state = streaming(3)
    state.on_frame(2, 3 * T)
    summary = state.summary(3 * T)
    assert summary["valid"] is True and summary["repeated"] == 1 and summary["ok"] == 2
