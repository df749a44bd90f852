"""The bus factory on python-can's flags, and real udp_multicast buses on a port of their own."""

from __future__ import annotations

import argparse
import socket

import can
import pytest

from hevhil.canio import bus as hbus
from hevhil.canio import multicast_scope
from hevhil.canio.inbox import BusReader, Inbox
from hevhil.errors import BusError

WAIT_S = 2.0  # bounded wait for a frame on the local host


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    hbus.add_bus_arguments(parser)
    return parser.parse_args(list(argv))


@pytest.fixture(autouse=True)
def no_can_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("CAN_INTERFACE", raising=False)
    monkeypatch.delenv("CAN_CHANNEL", raising=False)


@pytest.fixture()
def port() -> int:
    return hbus.free_udp_port()


def test_default_is_vcan0_if_present_else_ipv4_multicast_with_ttl_1() -> None:
    config = hbus.resolve(parse())
    if hbus.vcan_present():
        assert config == {"interface": "socketcan", "channel": "vcan0"}
    else:
        assert config == {"interface": "udp_multicast", "channel": "239.74.163.2",
                          "port": 43113, "hop_limit": 1, "multicast_interface": "127.0.0.1"}


def test_flags_beat_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CAN_INTERFACE", "udp_multicast")
    monkeypatch.setenv("CAN_CHANNEL", "239.74.163.9")
    assert hbus.resolve(parse())["channel"] == "239.74.163.9"
    config = hbus.resolve(parse("--channel", "239.74.163.7", "--bus-kwargs", "port=50123"))
    assert (config["channel"], config["port"], config["hop_limit"]) == ("239.74.163.7", 50123, 1)


def test_description_names_what_was_resolved() -> None:
    config = hbus.resolve(parse("-i", "udp_multicast", "--bus-kwargs", "port=50001"))
    assert hbus.describe(config) == ("udp_multicast 239.74.163.2 hop_limit=1 port=50001 "
                                     "interface=127.0.0.1: this host only")


def test_bus_that_cannot_be_opened_is_one_line_naming_it() -> None:
    with pytest.raises(BusError, match="interface=socketcan channel=nosuchcan0") as caught:
        hbus.open_bus(parse("-i", "socketcan", "-c", "nosuchcan0"))
    assert "\n" not in str(caught.value)


def test_two_buses_exchange_frames_filtered_to_the_receive_ids(port: int) -> None:
    args = parse("-i", "udp_multicast", "--bus-kwargs", f"port={port}")
    sender, _ = hbus.open_bus(args, receive_ids=[])
    receiver, description = hbus.open_bus(args, receive_ids=[0xB1])
    try:
        assert f"port={port}" in description
        sender.send(can.Message(arbitration_id=0xB2, data=b"\x01", is_extended_id=False))
        sender.send(can.Message(arbitration_id=0xB1, data=b"\x02", is_extended_id=True))
        sender.send(can.Message(arbitration_id=0xB1, data=b"\x03", is_extended_id=False))
        got = receiver.recv(WAIT_S)
        assert got is not None and bytes(got.data) == b"\x03" and not got.is_extended_id
    finally:
        sender.shutdown()
        receiver.shutdown()


def test_other_port_does_not_cross_talk(port: int) -> None:
    other = hbus.free_udp_port()
    a, _ = hbus.open_bus(parse("-i", "udp_multicast", "--bus-kwargs", f"port={port}"))
    b, _ = hbus.open_bus(parse("-i", "udp_multicast", "--bus-kwargs", f"port={other}"))
    try:
        b.send(can.Message(arbitration_id=0x10, data=b"x", is_extended_id=False))
        a.send(can.Message(arbitration_id=0x11, data=b"y", is_extended_id=False))
        first = a.recv(WAIT_S)  # a hears its own frame (udp_multicast echoes), never b's
        assert first is not None and first.arbitration_id == 0x11
        assert a.recv(0.2) is None
    finally:
        a.shutdown()
        b.shutdown()


def test_junk_datagram_is_counted_and_reception_goes_on(port: int) -> None:
    bus, _ = hbus.open_bus(parse("-i", "udp_multicast", "--bus-kwargs", f"port={port}"))
    inbox = Inbox()
    notifier = can.Notifier(bus, [inbox], timeout=0.05)
    try:
        with multicast_scope.sender(multicast_scope.LOOPBACK) as junk:
            junk.sendto(b"\xc1not msgpack", (hbus.MULTICAST_GROUP, port))
        bus.send(can.Message(arbitration_id=0x42, data=b"ok", is_extended_id=False))
        item = inbox.get(WAIT_S)
        assert item is not None and bytes(item[1].data) == b"ok"
        assert inbox.errors["junk"] == 1 and "CanOperationError" in inbox.last_error
    finally:
        notifier.stop()
        bus.shutdown()


def _wrapped(cause: Exception | None) -> can.CanOperationError:
    try:
        raise can.CanOperationError("python-can's wrapper") from cause
    except can.CanOperationError as exc:
        return exc


def test_inbox_tells_a_junk_datagram_from_a_failing_socket() -> None:
    inbox = Inbox()
    inbox.on_error(_wrapped(ValueError("unpack(b) received extra data")))  # python-can's unpack
    inbox.on_error(_wrapped(OSError(100, "Network is down")))  # select or recvmsg failed
    inbox.on_error(_wrapped(None))  # e.g. unexpected ancillary data
    assert inbox.errors == {"junk": 1, "bus_error": 2}


def _kernel_has_socketcan() -> bool:
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError:
        return False
    return True


@pytest.mark.skipif(_kernel_has_socketcan(),
                    reason="this kernel has SocketCAN: the message under test cannot occur")
def test_a_kernel_without_socketcan_is_named_as_such() -> None:
    with pytest.raises(BusError, match=r"this kernel has no SocketCAN; the udp_multicast bus"):
        hbus.open_bus(parse("-i", "socketcan", "-c", "vcan0"))


def test_bus_reader_reads_in_the_callers_thread_counts_junk_and_feeds_listeners(
        port: int) -> None:
    args = parse("-i", "udp_multicast", "--bus-kwargs", f"port={port}")
    sender, _ = hbus.open_bus(args, receive_ids=[])
    bus, _ = hbus.open_bus(args, receive_ids=[0x42])
    recorded: list[can.Message] = []

    class Listener(can.Listener):
        def on_message_received(self, msg: can.Message) -> None:
            recorded.append(msg)

    reader = BusReader(bus, [Listener()])
    try:
        assert reader.get(0) is None  # nothing yet: no wait
        with multicast_scope.sender(multicast_scope.LOOPBACK) as junk:
            junk.sendto(b"\xc1not msgpack", (hbus.MULTICAST_GROUP, port))
        for payload in (b"a", b"b"):
            sender.send(can.Message(arbitration_id=0x42, data=payload, is_extended_id=False))
        first = reader.get(WAIT_S)
        assert first is not None and bytes(first[1].data) == b"a"
        assert reader.errors["junk"] == 1  # read past, counted, and reading went on
        rest = reader.get(WAIT_S)
        assert rest is not None and bytes(rest[1].data) == b"b" and reader.drain() == []
        assert [bytes(m.data) for m in recorded] == [b"a", b"b"]
    finally:
        sender.shutdown()
        bus.shutdown()
