"""udp_multicast at the edges: TTL 1 on the socket, junk and forged datagrams on a real bus.
Each test on a port of its own."""

from __future__ import annotations

import argparse
import os
import socket

import can
import msgpack
import pytest

from hevhil.canio import bus as hbus
from hevhil.canio import multicast_scope
from hevhil.canio.inbox import Inbox
from hevhil.protocol.codec import Decoder, Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.fault_plan import corrupt

WAIT_S = 2.0
COMMAND = {"EngineTorqueReq": 100.0, "MotorTorqueReq": 50.0, "ClutchForceReq": 4000.0,
           "StarterReq": 0, "IgnitionReq": 1, "DriveMode": 5}


def udp_args(port: int, *extra: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    hbus.add_bus_arguments(parser)
    return parser.parse_args(["-i", "udp_multicast", "--bus-kwargs", f"port={port}", *extra])


def test_default_multicast_socket_has_ttl_1_and_stays_on_the_link(monkeypatch) -> None:
    monkeypatch.delenv("CAN_INTERFACE", raising=False)
    monkeypatch.delenv("CAN_CHANNEL", raising=False)
    bus, description = hbus.open_bus(udp_args(hbus.free_udp_port()))
    try:
        # a second handle on the bus's own socket, as hevhil.canio.multicast_scope takes one
        with socket.socket(fileno=os.dup(bus.fileno())) as sock:
            assert sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 1
        assert "hop_limit=1" in description and hbus.MULTICAST_GROUP in description
    finally:
        bus.shutdown()


@pytest.fixture()
def pair():
    """A sender bus and a receiving node's bus (filtered to what the plant receives)."""
    dbc = load_dbc()
    port = hbus.free_udp_port()
    rx = Decoder(dbc, "PLANT")
    sender, _ = hbus.open_bus(udp_args(port), receive_ids=[])
    receiver, _ = hbus.open_bus(udp_args(port), receive_ids=rx.receive_ids)
    inbox = Inbox()
    notifier = can.Notifier(receiver, [inbox], timeout=0.05)
    yield dbc, port, sender, inbox, rx
    notifier.stop()
    sender.shutdown()
    receiver.shutdown()


def test_junk_and_forged_datagrams_are_rejected_and_reception_goes_on(pair) -> None:
    dbc, port, sender, inbox, rx = pair
    encoder = Encoder(dbc, "ECU_Command")
    good = [encoder.encode(COMMAND, step=k) for k in range(3)]
    with multicast_scope.sender(multicast_scope.LOOPBACK) as raw:
        for junk in (b"\xc1garbage", msgpack.packb({"no": "frame"}), b""):
            raw.sendto(junk, (hbus.MULTICAST_GROUP, port))
    sender.send(good[0])
    sender.send(corrupt(good[1], "crc", dbc))
    sender.send(corrupt(good[1], "data_id", dbc))
    sender.send(good[1])
    sender.send(good[2])
    used = []
    while len(used) < 3 and (item := inbox.get(WAIT_S)) is not None:
        values = rx.decode(item[1], 0)
        if values is not None:
            used.append(values["Step"])
    assert used == [0, 1, 2]  # every good frame got through, in order
    assert rx.states["ECU_Command"].counts["crc"] == 2  # wrong CRC, CRC with another data ID
    assert inbox.errors["junk"] >= 2  # undecodable datagrams counted by on_error
