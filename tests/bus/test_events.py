"""The event stream: one line per event with both times, sinks in order, the summary's list
bounded; clocks injected, no sleep."""

from __future__ import annotations

import logging

import pytest

from hevhil.runtime.events import ConsoleSink, EventLog, Events, Kind, clock_time

WALL = 1_700_000_000.25  # a made-up UNIX time


def stream(t: float | None = 8.004) -> tuple[Events, list]:
    seen: list = []
    events = Events("plant", sim_time=lambda: t, wall=lambda: WALL)
    events.subscribe(seen.append)
    return events, seen


def test_an_event_line_has_the_simulated_and_the_wall_time_the_cause_and_the_action() -> None:
    events, seen = stream()
    events.emit(Kind.SAFE_STATE, "ECU_Command", "timed out (3 cycles, last valid at 7.998 s)",
                "safe state, torque ramp to 0 at 2000 Nm/s, clutch open",
                conditions=("safe_state",), failed=True)
    assert seen[0].line() == (f"t=8.004 s ({clock_time(WALL)}) ECU_Command timed out (3 "
                              "cycles, last valid at 7.998 s): safe state, torque ramp to 0 at "
                              "2000 Nm/s, clutch open")
    assert clock_time(WALL).endswith(".250")


def test_an_event_as_json_names_its_kind_time_and_conditions() -> None:
    events, _ = stream()
    event = events.emit(Kind.REJECTED, "ECU_Command", "2 frames rejected", failed=True,
                        ended=True, counts={"crc": 2}, t_s=5.0)
    record = event.as_dict()
    assert record["kind"] == "rejected_frames" and record["t_s"] == 5.0
    assert record["wall_utc"] == "2023-11-14T22:13:20.250+00:00"
    assert record["conditions"] == [] and record["failed"] is True and record["ended"] is True
    assert record["data"] == {"counts": {"crc": 2}}


def test_without_a_simulated_time_the_line_starts_with_the_wall_time() -> None:
    events, seen = stream(t=None)
    events.emit(Kind.SEND_OUTAGE, "PLANT_Heartbeat", "cannot be sent: down")
    assert seen[0].line() == f"({clock_time(WALL)}) PLANT_Heartbeat cannot be sent: down"


def test_sinks_see_every_event_in_the_order_they_subscribed() -> None:
    events, order = Events("ecu", wall=lambda: WALL), []
    events.subscribe(lambda e: order.append(("first", e.kind)))
    events.subscribe(lambda e: order.append(("second", e.kind)))
    events.emit(Kind.PEER_LOST, "PLANT", "lost")
    assert order == [("first", Kind.PEER_LOST), ("second", Kind.PEER_LOST)]


def test_the_console_sink_warns_of_a_failure_and_tells_the_rest(
        caplog: pytest.LogCaptureFixture) -> None:
    events, _ = stream()
    events.subscribe(ConsoleSink(logging.getLogger("plant_node.events")))
    caplog.set_level(logging.INFO, logger="plant_node.events")
    events.emit(Kind.PEER_LOST, "ECU", "lost", failed=True)
    events.emit(Kind.PEER_BACK, "ECU", "back", failed=False)
    events.emit(Kind.STOPPED, "run", "stopped by SIGTERM")
    assert [r.levelno for r in caplog.records] == [logging.WARNING, logging.INFO, logging.INFO]


def test_the_summarys_log_keeps_the_first_events_and_counts_them_all() -> None:
    events, _ = stream()
    kept = EventLog(limit=2)
    events.subscribe(kept)
    for _ in range(3):
        events.emit(Kind.OVERRUNS, "loop", "late")
    events.emit(Kind.RESYNC, "PLANT_Heartbeat", "synchronised")
    summary = kept.summary()
    assert len(summary["events"]) == 2 and summary["events_not_kept"] == 2
    assert summary["event_counts"] == {"overruns": 3, "resync": 1}
