"""The in-kernel ID filter on udp_multicast: it drops foreign IDs before python-can sees them,
and never drops a frame python-can's own filters would let through."""

from __future__ import annotations

import argparse
import os
import socket
import sys

import can
import msgpack
import pytest
from can.interfaces.udp_multicast.utils import pack_message

from hevhil.canio import bus as hbus
from hevhil.canio import multicast_scope, udp_filter

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="socket filters are Linux's")
WAIT_S = 2.0
RECEIVE = [0x05, 0xA0, 0x701]  # a fixint, a uint8 and a uint16 in msgpack
SENTINEL = 0x701


def frames() -> list[can.Message]:
    """In-set and foreign IDs, standard and extended, each msgpack integer width."""
    def frame(can_id: int, extended: bool = False) -> can.Message:
        return can.Message(arbitration_id=can_id, data=b"\x01", is_extended_id=extended)
    return [frame(0x05), frame(0x06), frame(0xA0), frame(0xA1), frame(0x123), frame(0x7FF),
            frame(0xA0, True), frame(0x1000_00A0, True), frame(0x1000_0123, True),
            frame(SENTINEL)]


@pytest.fixture()
def args() -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    hbus.add_bus_arguments(parser)
    return parser.parse_args(["-i", "udp_multicast", "--bus-kwargs",
                              f"port={hbus.free_udp_port()}"])


def received_ids(bus: can.BusABC) -> list[tuple[int, bool]]:
    """(ID, extended) of what python-can hands over, up to the standard SENTINEL frame."""
    got = []
    while (msg := bus.recv(WAIT_S)) is not None:
        got.append((msg.arbitration_id, msg.is_extended_id))
        if msg.arbitration_id == SENTINEL and not msg.is_extended_id:
            break
    return got


FRAME_PREFIX = pack_message(can.Message())[:12]  # the fixmap, "timestamp", float64 marker
JUNK = [b"", b"\xc1", b"\x8b\xa9t", msgpack.packb({"arbitration_id": 0x123})]


def raw_datagrams(bus: can.BusABC, junk_expected: int) -> tuple[list[int], list[bytes]]:
    """What reached the bus's socket, read past python-can: the IDs of python-can frames in
    order up to the SENTINEL, and the other datagrams (sent from another socket, so in no
    guaranteed order relative to the frames)."""
    ids: list[int] = []
    junk: list[bytes] = []
    with socket.socket(fileno=os.dup(bus.fileno())) as sock:
        sock.settimeout(WAIT_S)
        while SENTINEL not in ids or len(junk) < junk_expected:
            data = sock.recv(4096)
            if data.startswith(FRAME_PREFIX):
                ids.append(msgpack.unpackb(data)["arbitration_id"])
            else:
                junk.append(data)
    return ids, junk


def test_python_can_still_packs_frames_the_way_the_filter_reads_them() -> None:
    assert udp_filter.layout_matches()
    packed = pack_message(can.Message(arbitration_id=0xA0))
    assert packed[udp_filter.ID_OFFSET:][:2] == b"\xcc\xa0"


def test_kernel_drops_foreign_ids_and_keeps_what_python_can_would_accept(
        args: argparse.Namespace) -> None:
    sender, _ = hbus.open_bus(args)
    filtered, description = hbus.open_bus(args, RECEIVE)
    config = hbus.resolve(args)
    software_only = can.Bus(**hbus.can_kwargs(config), can_filters=hbus.receive_filters(RECEIVE))
    multicast_scope.confine_bus(software_only, config["channel"], config[hbus.MULTICAST_INTERFACE])
    try:
        assert "filtered in the kernel" in description
        sender.send(can.Message(arbitration_id=SENTINEL, is_extended_id=False))  # all listening
        assert received_ids(filtered) == received_ids(software_only) == [(SENTINEL, False)]
        for frame in frames():
            sender.send(frame)
        expected = [(0x05, False), (0xA0, False), (SENTINEL, False)]
        assert received_ids(filtered) == received_ids(software_only) == expected
    finally:
        for bus in (sender, filtered, software_only):
            bus.shutdown()


def test_what_reaches_the_socket_is_the_receive_ids_low_bits_and_all_junk(
        args: argparse.Namespace) -> None:
    sender, _ = hbus.open_bus(args)
    filtered, _ = hbus.open_bus(args, RECEIVE)
    config = hbus.resolve(args)
    try:
        with multicast_scope.sender(config[hbus.MULTICAST_INTERFACE]) as other:
            for datagram in JUNK:  # too short to read an ID from, or not python-can's layout
                other.sendto(datagram, (config["channel"], config["port"]))
        for frame in frames():
            sender.send(frame)
        ids, junk = raw_datagrams(filtered, len(JUNK))
        # Extended IDs whose low 11 bits match pass the kernel; python-can's filter drops them.
        assert ids == [0x05, 0xA0, 0xA0, 0x1000_00A0, SENTINEL]
        assert sorted(junk) == sorted(JUNK)
    finally:
        sender.shutdown()
        filtered.shutdown()


def test_a_filter_the_kernel_cannot_take_leaves_python_cans_filters_on(
        args: argparse.Namespace) -> None:
    many = list(range(0, 0x7FF, 2))  # 1024 IDs: more than one-byte BPF jumps can reach
    bus, description = hbus.open_bus(args, many)
    try:
        assert "software filters: the kernel filter was not attached (a BPF jump" in description
    finally:
        bus.shutdown()


def test_no_receive_ids_attaches_nothing_as_python_can_reads_no_filters(
        args: argparse.Namespace) -> None:
    bus, description = hbus.open_bus(args, [])
    try:
        assert "kernel" not in description
        assert udp_filter.attach(bus, []) == "no filters"
    finally:
        bus.shutdown()


def test_program_jumps_stay_inside_it() -> None:
    program = udp_filter.program(range(0, 0x7FF, 16))  # 128 IDs
    for pc, (code, jt, jf, k) in enumerate(program):
        if code != udp_filter.RET:
            targets = [pc + 1 + k] if code == udp_filter.JA else [pc + 1 + jt, pc + 1 + jf]
            assert all(t < len(program) for t in targets), (pc, code)
    assert program[-1] == (udp_filter.RET, 0, 0, udp_filter.ACCEPT)
