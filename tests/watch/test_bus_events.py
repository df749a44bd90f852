"""The nodes' events as a listener sees them on the bus (monitor, dump, dashboard): the safe
states the status frames carry, a node gone, another DBC's hash, fed real frames at made-up
times."""

from __future__ import annotations

import re
import sys

import can
import pytest
from rich.console import Console
from traffic import SIGNALS, TICK_NS, frames

from hevhil import console
from hevhil.canio.bus import free_udp_port
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.events import Kind
from hevhil.runtime.nodes import heartbeat
from hevhil.tools.dump import BusWatch, CandumpFormatter, dump
from hevhil.tools.monitor import render
from hevhil.tools.monitor.state import MonitorState

DBC = load_dbc()
T0 = 1_700_000_000 * 10**9
SAFE = DBC.code("DriveMode", "SAFE")


def fed(ticks: int, change=lambda k, name, values: values) -> MonitorState:  # noqa: ANN001
    """A monitor fed `ticks` control steps of traffic; `change` rewrites a frame's signals."""
    state = MonitorState(DBC, T0, bus_description="test")
    encoders = {m.name: Encoder(DBC, m.name) for m in DBC.db.messages}
    names = {m.frame_id: m.name for m in DBC.db.messages}
    for k, msg in frames(DBC, ticks):
        name = names[msg.arbitration_id]
        sent = SIGNALS.get(name) or heartbeat(DBC)
        values = change(k, name, dict(sent))
        if values is None:
            continue  # this frame is not sent
        if values != sent:
            encoders[name].counter = (state.receiver.states[name].last_counter or 0) + 1
            encoders[name].counter %= DBC.counter_modulo
            msg = encoders[name].encode(values, step=k)
        msg.timestamp = (T0 + k * TICK_NS) / 1e9
        state.ingest(msg)
        if k % 50 == 0:
            state.refresh(T0 + k * TICK_NS)
    state.refresh(T0 + ticks * TICK_NS)
    return state


def test_the_plants_commandtimeout_flag_is_its_safe_state_set_and_cleared() -> None:
    def timeout_between_1_and_2_s(k: int, name: str, values: dict) -> dict:
        if name == "PLANT_Status":
            values["CommandTimeout"] = int(500 <= k < 1000)
        return values

    state = fed(1500, timeout_between_1_and_2_s)
    set_, cleared = [e for e in state.events if e.subject == "PLANT"]
    assert set_.kind is Kind.SAFE_STATE and set_.failed is True
    assert set_.cause == ("CommandTimeout set (PLANT_Status): it holds the last command or "
                          "ramps down")
    assert cleared.kind is Kind.SAFE_STATE_LEFT and cleared.failed is False
    assert set_.wall_s == pytest.approx((T0 + 500 * TICK_NS) / 1e9)


def test_the_ecus_safe_command_at_start_up_is_no_event_but_one_later_is() -> None:
    def modes(k: int, name: str, values: dict) -> dict:
        if name == "ECU_Command":
            values["DriveMode"] = SAFE if k < 100 or 600 <= k < 700 else 5
        return values

    state = fed(1000, modes)
    told = [(e.kind, e.cause) for e in state.events if e.subject == "ECU"]
    assert told == [(Kind.SAFE_STATE, "DriveMode SAFE (ECU_Command): zero torque, clutch open"),
                    (Kind.SAFE_STATE_LEFT, "DriveMode HYBRID (ECU_Command): out of its safe "
                                           "state")]


def test_a_node_that_goes_silent_is_lost_and_its_messages_time_out() -> None:
    state = fed(4000, lambda k, name, values: None if name.startswith("ECU") and k >= 1000
                else values)
    kinds = {(e.kind, e.subject) for e in state.events}
    assert (Kind.RX_TIMEOUT, "ECU_Command") in kinds and (Kind.PEER_LOST, "ECU") in kinds
    command = next(e for e in state.events if e.subject == "ECU_Command")
    assert re.fullmatch(r"timed out \(3 cycles, no valid frame for 0\.\d{3} s\)",
                        command.cause)
    assert not any(e.subject.startswith("PLANT") for e in state.events)


def test_a_heartbeat_with_another_dbcs_hash_is_told_once() -> None:
    def other(k: int, name: str, values: dict) -> dict:
        if name == "ECU_Heartbeat":
            return {"DbcHash": DBC.hash32 ^ 1, "ProtocolVersion": DBC.protocol_version}
        return values

    state = fed(1500, other)
    (event,) = [e for e in state.events if e.kind is Kind.DBC_MISMATCH]
    assert event.subject == "ECU" and f"{DBC.hash32 ^ 1:08x} is not this DBC's" in event.cause


def test_the_monitor_shows_the_newest_events_first() -> None:
    state = fed(4000, lambda k, name, values: None if name.startswith("ECU") and k >= 1000
                else values)
    out = Console(width=250, record=True, color_system=None)
    out.print(render(state))
    text = out.export_text()
    assert "events (as the bus shows them" in text
    assert "ECU lost: ECU_Heartbeat timed out" in text


def test_dump_tells_the_events_on_stderr_and_keeps_stdout_candump(
        capsys: pytest.CaptureFixture[str]) -> None:
    console.setup("hevhil dump")
    channel = f"events-{free_udp_port()}"
    with can.Bus(interface="virtual", channel=channel) as sender, \
            can.Bus(interface="virtual", channel=channel) as receiver:
        status = Encoder(DBC, "PLANT_Status")
        for timeout in (0, 1):
            sender.send(status.encode({**SIGNALS["PLANT_Status"], "CommandTimeout": timeout}))
        printed = dump(receiver, CandumpFormatter("vcan0"), sys.stdout, count=2,
                       watch=BusWatch(DBC))
    out = capsys.readouterr()
    assert printed == 2 and out.out.count("\n") == 2 and "300" in out.out
    assert "hevhil dump: (" in out.err and "PLANT CommandTimeout set (PLANT_Status)" in out.err
