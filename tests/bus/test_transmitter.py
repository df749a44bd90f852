"""A node's Transmitter: a send that fails is counted and told once per outage (an event),
never raised."""

from __future__ import annotations

import can
import pytest

from hevhil import console
from hevhil.canio.inbox import BusReader
from hevhil.config import load_config
from hevhil.config.paths import default_config_dir, default_dbc_path
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.events import clock_time
from hevhil.runtime.nodes import Started, Transmitter, node_events

WALL = 1_700_000_000.5


def started_on(bus: can.BusABC, node: str) -> Started:
    events, kept = node_events(node)
    events.wall = lambda: WALL  # a fixed wall clock for the test
    return Started(load_dbc(default_dbc_path()), load_config(default_config_dir()), bus,
                   "flaky", BusReader(bus), events=events, event_log=kept)


class FlakyBus(can.BusABC):
    """Sends fail while `down` is set, as a socket does with its link down (ENETDOWN)."""

    def __init__(self) -> None:
        super().__init__(channel="flaky")
        self.down = False
        self.frames: list[can.Message] = []

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.down:
            raise can.CanOperationError("Failed to transmit: [Errno 100] Network is down")
        self.frames.append(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[None, bool]:
        return None, False


def test_an_outage_is_one_line_then_one_line_when_sends_succeed(
        capsys: pytest.CaptureFixture[str]) -> None:
    console.setup("plant")  # as the plant node's main does
    bus = FlakyBus()
    started = started_on(bus, "PLANT")
    tx = Transmitter(started, "PLANT")
    heartbeat = {"DbcHash": 1, "ProtocolVersion": 1}
    tx.send("PLANT_Heartbeat", heartbeat)
    bus.down = True
    for _ in range(3):
        tx.send("PLANT_Heartbeat", heartbeat)
    bus.down = False
    tx.send("PLANT_Heartbeat", heartbeat)
    lines = capsys.readouterr().err.splitlines()
    at = clock_time(WALL)
    assert lines == [f"plant: ({at}) PLANT_Heartbeat cannot be sent: Failed to transmit: "
                     "[Errno 100] Network is down: frames counted as lost until sends succeed",
                     f"plant: ({at}) PLANT_Heartbeat sent again after 3 lost frames"]
    assert started.event_log.counts == {"send_outage": 1, "send_resumed": 1}
    assert tx.sent["PLANT_Heartbeat"] == 2 and len(bus.frames) == 2
    assert tx.summary()["send_errors"] == {"CanOperationError": 3}


def test_the_os_error_under_python_cans_message_is_named_and_outages_stop_being_said(
        capsys: pytest.CaptureFixture[str]) -> None:
    class UdpLikeBus(FlakyBus):  # python-can's udp_multicast: the errno only in the cause
        def send(self, msg: can.Message, timeout: float | None = None) -> None:
            if self.down:
                raise can.CanOperationError("failed to send via socket") from OSError(
                    105, "No buffer space available")
            self.frames.append(msg)

    console.setup("ecu")
    bus = UdpLikeBus()
    started = started_on(bus, "ECU")
    tx = Transmitter(started, "ECU")
    heartbeat = {"DbcHash": 1, "ProtocolVersion": 1}
    for _ in range(8):  # a flapping link: eight one-frame outages
        bus.down = True
        tx.send("ECU_Heartbeat", heartbeat)
        bus.down = False
        tx.send("ECU_Heartbeat", heartbeat)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].endswith("ECU_Heartbeat cannot be sent: failed to send via socket ([Errno "
                             "105] No buffer space available): frames counted as lost until "
                             "sends succeed")
    assert len(lines) == 2 * 5 and lines[-1].endswith(
        "ECU_Heartbeat sent again after 1 lost frame; further send outages are only counted")
    assert tx.summary()["send_errors"] == {"CanOperationError": 8} and tx.outages == 8
