"""A node's Transmitter: a send that fails is counted and said once per outage, never raised."""

from __future__ import annotations

import can
import pytest

from hevhil import console
from hevhil.canio.inbox import BusReader
from hevhil.config import load_config
from hevhil.config.paths import default_config_dir, default_dbc_path
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.nodes import Started, Transmitter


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
    started = Started(load_dbc(default_dbc_path()), load_config(default_config_dir()), bus,
                      "flaky", BusReader(bus))
    tx = Transmitter(started, "PLANT")
    heartbeat = {"DbcHash": 1, "ProtocolVersion": 1}
    tx.send("PLANT_Heartbeat", heartbeat)
    bus.down = True
    for _ in range(3):
        tx.send("PLANT_Heartbeat", heartbeat)
    bus.down = False
    tx.send("PLANT_Heartbeat", heartbeat)
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["plant: cannot send PLANT_Heartbeat: Failed to transmit: [Errno 100] "
                     "Network is down (counting until sends succeed)",
                     "plant: sending again after 3 lost frames"]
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
    started = Started(load_dbc(default_dbc_path()), load_config(default_config_dir()), bus,
                      "flaky", BusReader(bus))
    tx = Transmitter(started, "ECU")
    heartbeat = {"DbcHash": 1, "ProtocolVersion": 1}
    for _ in range(8):  # a flapping link: eight one-frame outages
        bus.down = True
        tx.send("ECU_Heartbeat", heartbeat)
        bus.down = False
        tx.send("ECU_Heartbeat", heartbeat)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == ("ecu: cannot send ECU_Heartbeat: failed to send via socket ([Errno 105] "
                        "No buffer space available) (counting until sends succeed)")
    assert len(lines) == 2 * 5 + 1 and lines[-1] == "ecu: further send outages are only counted"
    assert tx.summary()["send_errors"] == {"CanOperationError": 8} and tx.outages == 8
