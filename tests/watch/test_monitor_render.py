"""The monitor's pure render on a state fed with real frames at made-up times (no terminal)."""

from __future__ import annotations

import re
from collections.abc import Callable

import can
import pytest
from rich.console import Console
from traffic import TICK_NS, frames

from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.tools.monitor import render
from hevhil.tools.monitor.state import MonitorState, nominal_bits

T0 = 1_700_000_000 * 10**9  # wall-clock ns, as python-can timestamps are


def text(state: MonitorState) -> str:
    console = Console(width=250, record=True, color_system=None)
    console.print(render(state))
    return console.export_text()


def row(output: str, name: str) -> list[str]:
    line = next(line for line in output.splitlines() if f" {name} " in line)
    return [cell.strip() for cell in line.split("│")[1:-1]]


def fed(seconds: float,
        skip: Callable[[int, can.Message], bool] = lambda k, msg: False) -> MonitorState:
    """A state fed `seconds` of DBC traffic, stamped on the exact 2 ms grid."""
    dbc = load_dbc()
    state = MonitorState(dbc, T0, bus_description="virtual test")
    for k, msg in frames(dbc, int(seconds * 1e9) // TICK_NS):
        if not skip(k, msg):
            msg.timestamp = (T0 + k * TICK_NS) / 1e9
            state.ingest(msg)
    return state


def test_rates_match_the_dbc_cycle_times_and_signals_are_decoded() -> None:
    state = fed(2.0)
    state.refresh(T0 + 2 * 10**9)
    out = text(state)
    speeds = row(out, "PLANT_Speeds")
    assert speeds[:6] == ["0x0B1", "PLANT_Speeds", "1000", "2.00", "2", "2"]
    assert speeds[6] == "ok" and speeds[7:12] == ["0", "0", "0", "0", "0"]
    assert "EngineSpeed 800.0 rpm" in speeds[12] and "ClutchState SLIPPING" in speeds[12]
    status = row(out, "PLANT_Status")
    assert status[2:5] == ["20", "100.00", "100"]
    assert "LiningTemp 80.0 degC" in status[12]
    # nodes: the value-table names, loop health and the DBC hash check
    plant, ecu = row(out, "PLANT"), row(out, "ECU")
    assert plant[1:4] == ["clutch SLIPPING", "2", "0.4 ms"]
    assert "same as ours" in plant[5]
    assert ecu[1] == "drive CLUTCH_SLIP, case III" and "same as ours" in ecu[5]


def test_bus_load_is_the_frames_bits_over_the_bitrate() -> None:
    state = fed(2.0)
    state.refresh(T0 + 2 * 10**9)
    # last second: 3 x 500 frames of 8/6/8 bytes, 10 + 10 status frames, 1 + 1 heartbeats
    bits = 500 * (nominal_bits(8) + nominal_bits(6) + nominal_bits(8)) \
        + 20 * nominal_bits(8) + 2 * nominal_bits(8)
    measured, worst = state.bus_load()
    assert measured == pytest.approx(bits / 500_000, rel=0.01)
    assert worst > measured
    assert f"load {measured:.1%} of 500 kbit/s" in text(state)


def test_staleness_and_timeout_after_the_sender_stops() -> None:
    state = fed(1.0)
    state.refresh(T0 + 1_000_000_000 + 50_000_000)  # 50 ms after the last tick of the second
    speeds = row(text(state), "PLANT_Speeds")
    assert speeds[5] == "52" and speeds[6] == "STALE" and speeds[10] == "1"


def test_counter_crc_and_dlc_errors_are_counted_per_message() -> None:
    def lose_some(k: int, msg: can.Message) -> bool:
        return msg.arbitration_id == 0x0B1 and k in (100, 200, 201)   # two gaps

    state = fed(1.0, skip=lose_some)
    dbc = load_dbc()
    good = next(m for _, m in frames(dbc, 1) if m.arbitration_id == 0x0B0)
    bad_crc = can.Message(arbitration_id=0x0B0, is_extended_id=False,
                          data=bytes([good.data[0] ^ 0xFF, *good.data[1:]]), timestamp=1.0)
    short = can.Message(arbitration_id=0x0B0, is_extended_id=False, data=good.data[:4],
                        timestamp=1.0)
    unknown = can.Message(arbitration_id=0x555, is_extended_id=False, data=b"\x00", timestamp=1.0)
    for msg in (bad_crc, short, unknown):
        msg.timestamp = (T0 + 999 * 10**6) / 1e9
        state.ingest(msg)
    state.refresh(T0 + 10**9)
    out = text(state)
    assert row(out, "PLANT_Speeds")[7] == "2"            # two counter jumps (lost frames)
    torques = row(out, "PLANT_Torques")
    assert torques[7:12] == ["0", "1", "0", "0", "1"]     # counter, CRC, range, timeout, DLC
    assert re.search(r"ignored unknown_id 1", out)


def test_never_seen_message_times_out_after_its_start_up_allowance() -> None:
    state = fed(1.0, skip=lambda k, msg: msg.arbitration_id == 0x301)
    state.refresh(T0 + 10**9 + 100_000_000)  # > 10 cycles of 100 ms without ECU_Status
    status = row(text(state), "ECU_Status")
    assert status[2] == "0" and status[6] == "none" and status[10] == "1"


def test_values_show_the_digits_of_their_dbc_resolution() -> None:
    """9.2 km/h decodes as 9.200000000000001 from its raw 184 x 0.05; the monitor shows 9.2."""
    dbc = load_dbc()
    state = MonitorState(dbc, T0, bus_description="virtual test")
    signals = {"EngineSpeed": 1262.25, "MotorSpeed": 1262.25, "VehicleSpeed": 9.2,
               "ClutchState": 1}
    frame = Encoder(dbc, "PLANT_Speeds").encode(signals, 0)
    assert dbc.message("PLANT_Speeds").decode(frame.data)["VehicleSpeed"] != 9.2  # the artefact
    frame.timestamp = T0 / 1e9
    state.ingest(frame)
    state.refresh(T0 + 10**6)
    out = row(text(state), "PLANT_Speeds")[12]
    assert "VehicleSpeed 9.2 km/h" in out and "EngineSpeed 1262.25 rpm" in out


def rendered(state: MonitorState, width: int, height: int) -> list[str]:
    console = Console(width=width, height=height, record=True, color_system=None)
    console.print(render(state, width, height))
    return console.export_text().rstrip("\n").splitlines()


def busy_state() -> MonitorState:
    """Two seconds of traffic with a gap (counter jumps) and a few events."""
    state = fed(2.0, skip=lambda k, msg: msg.arbitration_id == 0x0B1 and k in (100, 200, 201))
    state.refresh(T0 + 2 * 10**9 + 50_000_000)  # stale: events to show
    return state


@pytest.mark.parametrize("width, height", [(80, 24), (120, 40), (200, 50)])
def test_the_console_fits_the_terminal_and_shows_more_when_wider(width: int,
                                                                 height: int) -> None:
    state = busy_state()
    lines = rendered(state, width, height)
    assert max(len(line) for line in lines) <= width
    assert len(lines) <= height
    text = "\n".join(lines)
    # every message, by its whole name, with its state and its counter errors, at any width
    for name in ("ECU_Command", "PLANT_Torques", "PLANT_Speeds", "PLANT_Status", "ECU_Status",
                 "PLANT_Heartbeat", "ECU_Heartbeat"):
        assert f" {name} " in text, (name, text)
    assert "STALE" in text and "…" not in text
    speeds = next(line for line in lines if " PLANT_Speeds " in line)
    if width < 120:
        assert "ctr 2 tmo 1" in speeds and "0x0B1" not in speeds   # compact: errors in words
    else:
        assert "0x0B1" in speeds                                    # IDs and error columns
    assert ("EngineSpeed" in text) == (width >= 180)                # the signals: wide only
    assert " PLANT " in text and " ECU " in text
    assert any(line.startswith("events") for line in lines)         # its title on one line
