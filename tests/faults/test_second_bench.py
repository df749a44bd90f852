"""Another bench on a node's bus (a second plant or ECU: its heartbeat on our own ID; before a
node sends, a run's traffic) is one line and exit status 2, not a run that hangs and fails on
frames lost."""

from __future__ import annotations

import can
import pytest
from support import second_bench
from support.procs import bus_flags, child

from hevhil.canio.bus import free_udp_port
from hevhil.canio.inbox import BusReader
from hevhil.canio.own_frames import ForeignBench, OwnFrames
from hevhil.runtime.node_cli import EXIT_USAGE

HEARTBEAT = 0x700
WAIT_S = 120.0  # a bound only


def frame(data: bytes, can_id: int = HEARTBEAT) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False)


def own(echoes: bool = True) -> OwnFrames:
    return OwnFrames({HEARTBEAT: "PLANT_Heartbeat"}, echoes, "PLANT", "udp_multicast test")


def test_our_own_copies_pass_and_another_nodes_frame_stops_us() -> None:
    frames = own()
    frames.sent(frame(b"\x01" * 8))
    frames.heard(frame(b"\x01" * 8))   # udp_multicast's loopback copy
    with pytest.raises(ForeignBench, match=r"another bench is on this bus: a PLANT_Heartbeat "
                                            r"\(0x700\) this plant did not send"):
        frames.heard(frame(b"\x02" * 8))


def test_the_very_same_bytes_from_another_node_are_caught_by_our_own_copy() -> None:
    frames = own()
    frames.sent(frame(b"\x01" * 8))
    frames.heard(frame(b"\x01" * 8))   # the other node's, identical: takes our pending one
    with pytest.raises(ForeignBench):
        frames.heard(frame(b"\x01" * 8))   # then our own copy finds none


def test_without_echoes_any_frame_on_our_id_is_another_node() -> None:
    frames = own(echoes=False)        # SocketCAN: no copy of our own frames comes back
    frames.sent(frame(b"\x01" * 8))
    with pytest.raises(ForeignBench):
        frames.heard(frame(b"\x01" * 8))


def test_the_reader_drops_our_copies_and_returns_the_rest() -> None:
    with can.Bus(interface="virtual", channel="own-frames") as rx, \
            can.Bus(interface="virtual", channel="own-frames") as tx:
        frames = own()
        reader = BusReader(rx, own=frames)
        frames.sent(frame(b"\x05" * 8))
        tx.send(frame(b"\x05" * 8))
        tx.send(frame(b"\x00", can_id=0x0A0))
        item = reader.get(WAIT_S)
        assert item is not None and item[1].arbitration_id == 0x0A0
        tx.send(frame(b"\x06" * 8))
        with pytest.raises(ForeignBench):
            reader.get(WAIT_S)


@pytest.mark.slow
def test_a_second_run_on_the_same_port_stops_with_one_line_and_status_2_and_the_first_goes_on(
        ) -> None:
    port = free_udp_port()
    # an hour of lockstep (about 7 minutes of wall time compiled): the first run must outlast
    # the second's start and refusal on a loaded host (600 s ran out under CI's load)
    first = child("hevhil.cli", "run", "--clock", "lockstep", "--duration", "3600",
                  *bus_flags(port), name="first run")
    second = None
    try:
        first.wait_for("plant: t=1 s", timeout_s=WAIT_S)
        second = child("hevhil.cli", "run", "--clock", "lockstep", "--duration", "3",
                       *bus_flags(port), name="second run")
        assert second.wait(WAIT_S) == EXIT_USAGE, second.tail(40)
        said = [line for line in second.lines if "another bench is on this bus" in line]
        assert said and f"port={port}" in said[0], second.tail(40)
        # The newcomer sent nothing that disturbs the run already there: it goes on.
        progress = len(first.lines)
        first.wait_until(lambda seen: any("plant: t=" in line for line in seen[progress:]),
                         WAIT_S, "no progress line after the second run ended")
        assert first.poll() is None, first.tail()
        assert not [line for line in first.lines if "another bench" in line], first.tail()
    finally:  # SIGTERM: a run stops its nodes (a SIGKILLed one would leave them running)
        first.stop()
        if second is not None:
            second.stop()


@pytest.fixture
def virtual_bus(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch):
    """A python-can virtual channel of the test's own (no echo of a node's own frames, as on
    SocketCAN), its argv for a node, and a second bus on it for the other bench. No warm-up:
    it would freeze and lock this test process's memory."""
    monkeypatch.setenv("HEVHIL_WARM_UP", "0")
    channel = f"second-bench-{request.node.name}"
    other = can.Bus(interface="virtual", channel=channel)
    yield ["-i", "virtual", "-c", channel], other
    other.shutdown()


def test_a_plant_hearing_a_command_before_its_first_step_stops_sending_nothing(
        virtual_bus) -> None:
    said = second_bench.plant_refuses_a_command_before_its_first_step(*virtual_bus)
    assert said.startswith("another bench is on this bus: an ECU_Command before this plant "
                           "sent its first step, answering another plant on virtual ")
    assert said.endswith("a CAN channel each (-c/--channel, e.g. a second vcan)")


def test_an_ecu_hearing_a_plant_before_its_first_heartbeat_stops_sending_nothing(
        virtual_bus) -> None:
    said = second_bench.ecu_refuses_plant_frames_before_its_first_heartbeat(*virtual_bus)
    assert said.startswith("another bench is on this bus: a PLANT_Speeds before this ECU "
                           "announced itself, from a plant already running on virtual ")
    assert said.endswith("; or, to take over that run's plant, start the ECU with --rejoin")
