"""The dashboard's state fed real DBC frames (tests/watch/traffic.py, encoded by the nodes' own
codec) with made-up receive times: no bus, no server, exact figures."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import can
import pytest

from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.tools.dashboard.live import SILENCE_NS, LiveState, signal_text
from hevhil.tools.dashboard.timeline import COLUMNS, ROW_STEPS, JerkFilter

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "watch"))
from traffic import SIGNALS, frames  # noqa: E402

T0_S = 1_000.0  # wall-clock seconds of the first frame
CONTROL_S = load_dbc().control_period_ns / 1e9  # one Step of the shipped DBC
CYCLE = [[0.0, 0.0], [1.0, 0.0], [13.0, 20.0], [30.0, 20.0]]


@pytest.fixture(scope="module")
def dbc():
    return load_dbc()


def fed(dbc, ticks: int, start_s: float = T0_S, state: LiveState | None = None) -> LiveState:
    """A state fed `ticks` control steps of full DBC traffic on the 2 ms grid."""
    state = state or LiveState(dbc, int(start_s * 1e9), "test bus", "hevhil run ...", CYCLE)
    for k, msg in frames(dbc, ticks):
        msg.timestamp = start_s + k * CONTROL_S
        state.ingest(msg)
    return state


def now_ns(ticks: int, start_s: float = T0_S) -> int:
    return int((start_s + ticks * CONTROL_S) * 1e9)


def test_rates_ages_and_a_clean_error_count_for_every_message(dbc) -> None:
    state = fed(dbc, 1500)  # 3 s
    view = state.view(now_ns(1500))
    by_name = {m["name"]: m for m in view["messages"]}
    assert set(by_name) == {m.name for m in dbc.db.messages}
    for name, row in by_name.items():
        assert row["rate_hz"] == pytest.approx(1000 / dbc.cycle_ms[name], rel=1e-6), name
        assert row["dbc_hz"] == pytest.approx(1000 / dbc.cycle_ms[name])
        assert row["status"] == "ok"
        assert row["errors"] == {"counter": 0, "crc": 0, "timeout": 0, "dlc": 0, "range": 0}
    assert by_name["PLANT_Speeds"]["frames"] == 1500
    assert view["silent"] is None and view["t"] == pytest.approx(1499 * CONTROL_S)


def test_every_signal_shows_its_latest_value_in_dbc_resolution(dbc) -> None:
    state = fed(dbc, 600)
    texts = state.view(now_ns(600))["signals"]
    assert set(texts) == {f"{m.name}.{s.name}" for m in dbc.db.messages for s in m.signals}
    assert texts["PLANT_Speeds.VehicleSpeed"] == "20.0"
    assert texts["PLANT_Torques.VehicleAccel"] == "0.4"     # not 0.4000000000000001
    assert texts["ECU_Command.DriveMode"] == "CLUTCH_SLIP"  # a value-table name, as cantools
    assert texts["PLANT_Speeds.ClutchState"] == "SLIPPING"
    assert texts["PLANT_Status.LatenessMax"] == "0.4"
    for message, values in SIGNALS.items():  # each one is what cantools decodes of the frame
        for signal, value in values.items():
            shown = texts[f"{message}.{signal}"]
            sig = dbc.message(message).get_signal_by_name(signal)
            if not sig.choices:
                assert float(shown) == pytest.approx(value, abs=sig.scale / 2)


def test_a_value_before_any_frame_is_a_dash_and_choices_are_names(dbc) -> None:
    signal = dbc.message("PLANT_Speeds").get_signal_by_name("ClutchState")
    assert signal_text(signal, None) == "-"
    assert signal_text(signal, 2) == "LOCKED"


def test_rejected_frames_are_counted_and_not_shown(dbc) -> None:
    state = fed(dbc, 100)
    bad = Encoder(dbc, "PLANT_Speeds").encode(
        {"EngineSpeed": 1.0, "MotorSpeed": 1.0, "VehicleSpeed": 99.0, "ClutchState": 0}, 7)
    bad.data[0] ^= 0xFF  # broken CRC
    bad.timestamp = T0_S + 100 * CONTROL_S
    state.ingest(bad)
    short = can.Message(arbitration_id=bad.arbitration_id, data=bytes(bad.data[:4]),
                        is_extended_id=False, timestamp=bad.timestamp)
    state.ingest(short)
    stranger = can.Message(arbitration_id=0x123, data=b"\x00", is_extended_id=False,
                           timestamp=bad.timestamp)
    state.ingest(stranger)
    view = state.view(now_ns(101))
    speeds = next(m for m in view["messages"] if m["name"] == "PLANT_Speeds")
    assert speeds["errors"]["crc"] == 1 and speeds["errors"]["dlc"] == 1
    assert view["signals"]["PLANT_Speeds.VehicleSpeed"] == "20.0"  # the bad frame's 99 unseen
    assert view["ignored"] == {"unknown_id": 1}


def test_rows_are_decimated_on_the_runs_own_time_with_the_drive_cycle_as_target(dbc) -> None:
    state = fed(dbc, 4000)  # 8 s
    rows, clear = state.timeline.rows_since(-1, 0)
    assert clear and len(rows) == 4000 // ROW_STEPS
    t = [row[0] for row in rows]
    assert t[0] == 0.0 and t[-1] == pytest.approx((4000 - ROW_STEPS) * CONTROL_S)
    steps = [b - a for a, b in zip(t, t[1:], strict=False)]
    assert steps == pytest.approx([ROW_STEPS * CONTROL_S] * len(steps))
    row = dict(zip(COLUMNS, rows[-1], strict=True))
    assert row["EngineSpeed"] == 800.0 and row["MotorSpeed"] == 1170.0
    assert row["ClutchForceReq"] == 4000 and row["DriveMode"] == 3
    assert row["TargetSpeed"] == pytest.approx(20.0 / 12.0 * (row["t"] - 1.0), abs=1e-3)
    # a client that has seen everything gets nothing; one row later, one row
    assert state.timeline.rows_since(state.timeline.run, state.timeline.seq) == ([], False)


def test_jerk_of_an_acceleration_ramp_settles_on_its_slope() -> None:
    jerk, slope = JerkFilter(CONTROL_S), 3.0  # m/s^3
    out = [jerk.step(slope * k * CONTROL_S, k) for k in range(2000)]
    assert out[0] is None
    assert out[-1] == pytest.approx(slope, rel=1e-3)
    assert all(not math.isnan(j) for j in out[1:])


def test_silence_names_the_run_announced_on_another_bus(dbc) -> None:
    state = LiveState(dbc, int(T0_S * 1e9), "udp_multicast port=43113", "hevhil run -i x")
    state.elsewhere = lambda: "a run is on another bus: hevhil dashboard --bus-kwargs port=48075"
    reason = state.view(int(T0_S * 1e9) + 2 * SILENCE_NS)["silent"]
    assert reason == ("no frame in 3.0 s on udp_multicast port=43113; a run is on another bus: "
                      "hevhil dashboard --bus-kwargs port=48075")


def test_silence_is_explained_and_the_next_frames_start_a_new_run(dbc) -> None:
    state = LiveState(dbc, int(T0_S * 1e9), "udp_multicast port=43113", "hevhil run -i x")
    reason = state.view(int(T0_S * 1e9) + 2 * SILENCE_NS)["silent"]
    assert "no frame in 3.0 s on udp_multicast port=43113" in reason
    assert "hevhil run -i x" in reason and "port of its own" in reason
    fed(dbc, 500, state=state)
    first_run = state.timeline.run
    later_s = T0_S + 500 * CONTROL_S + 5.0
    assert "frames so far, none for 5.0 s" in state.view(int(later_s * 1e9))["silent"]
    fed(dbc, 50, start_s=later_s, state=state)
    view = state.view(now_ns(50, later_s))
    assert state.timeline.run > first_run and view["t"] == pytest.approx(49 * CONTROL_S)
    assert any("a new run" in e["text"] for e in view["events"])
    speeds = next(m for m in view["messages"] if m["name"] == "PLANT_Speeds")
    assert speeds["frames"] == 50 and speeds["errors"]["timeout"] == 0  # this run's counters


def test_only_foreign_frames_point_at_another_dbc(dbc) -> None:
    state = LiveState(dbc, int(T0_S * 1e9), "bus", "hint")
    state.ingest(can.Message(arbitration_id=0x555, data=b"\x01", is_extended_id=False,
                             timestamp=T0_S))
    assert "another DBC" in state.view(int((T0_S + 2) * 1e9))["silent"]


def test_the_nodes_events_as_the_bus_shows_them_feed_the_page(dbc) -> None:
    state = fed(dbc, 100)
    status = Encoder(dbc, "PLANT_Status")
    status.counter = (state.judge.state("PLANT_Status").last_counter + 1) % 16  # in sequence
    for k, timeout in enumerate((0, 1)):
        msg = status.encode({**SIGNALS["PLANT_Status"], "CommandTimeout": timeout})
        msg.timestamp = T0_S + (100 + k * 50) * CONTROL_S
        state.ingest(msg)
    view = state.view(now_ns(200))
    assert view["nodes"]["plant"]["flags"] == ["CommandTimeout"]
    (event,) = [e for e in view["events"] if e["kind"] == "safe_state"]
    assert event["text"] == ("PLANT CommandTimeout set (PLANT_Status): it holds the last "
                             "command or ramps down") and event["failed"] is True


def test_a_dashboard_that_joins_a_run_under_way_finds_the_runs_time(dbc) -> None:
    """The first Step it sees is taken at face value; the heartbeat phase then corrects it."""
    state = LiveState(dbc, int(T0_S * 1e9), "bus", "hint")
    for k, msg in frames(dbc, 6000):
        if k >= 3000:  # it starts listening 6 s into the run
            msg.timestamp = T0_S + k * CONTROL_S
            state.ingest(msg)
    assert state.timeline.t == pytest.approx(5999 * CONTROL_S)
    rows, _ = state.timeline.rows_since(-1, 0)
    assert rows[0][0] >= 6.0  # the rows kept are on the corrected time base


def test_a_reader_catching_up_is_not_a_silent_bus(dbc) -> None:
    """Frames read 50 ms after they arrived (a busy host): their ages and validity are taken
    at the bus time read up to, so no timeout is declared for the reader's own lag."""
    state = LiveState(dbc, int(T0_S * 1e9), "bus", "hint")
    lag_ns = 50_000_000
    for k, msg in frames(dbc, 500):
        msg.timestamp = T0_S + k * CONTROL_S
        state.ingest(msg, fallback_ns=int(msg.timestamp * 1e9) + lag_ns)  # read 50 ms late
    view = state.view(now_ns(500) + lag_ns)
    speeds = next(m for m in view["messages"] if m["name"] == "PLANT_Speeds")
    assert speeds["status"] == "ok" and speeds["errors"]["timeout"] == 0
    assert view["reader_lag_ms"] == pytest.approx(50.0, abs=2.1)
