"""A bench ECU's diagnostics answering udsoncan, the ecosystem's client, over can-isotp.

`link` gives a running UDS server endpoint (ecu_node.diag) and a udsoncan client on a second
bus handle: python-can's `virtual` bus, or `udp_multicast` on a private port (both opened with
hevhil.canio.bus.open_bus). Time on the server side is a clock the test moves, so the S3 timeout and
the security delay are exercised without waiting. The client decodes DIDs with udsoncan's own
codecs, typed here from the README's table, not with hevhil's.
"""

from __future__ import annotations

import argparse
import itertools
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import isotp
import pytest
import udsoncan
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection
from udsoncan.exceptions import NegativeResponseException

from ecu_node.diag.calibration import Calibration
from ecu_node.diag.fault_memory import FaultContext, FaultMemory
from ecu_node.diag.live import LiveBoard, LiveValues
from ecu_node.diag.security import SecurityAccess
from ecu_node.diag.server import Identity, UdsServer
from ecu_node.diag.transport import Serving, serve
from hevhil.canio.bus import free_udp_port, open_bus
from hevhil.protocol.dbc import Dbc
from hevhil.protocol.uds.catalog import SERVER_RECEIVE_IDS, build_catalog
from hevhil.protocol.uds.dtcs import dtc_table
from hevhil.protocol.uds.security import key_for

SECRET = b"a secret for the tests"
SERIAL = "bench-ecu-7"
INITIAL = {"smc.k": 2.0, "smc.chi": 150.0, "smc.sigma": 0.5, "fuzzy_pi.kp_min": 5.0,
           "fuzzy_pi.kp_max": 40.0, "fuzzy_pi.ki_min": 10.0, "fuzzy_pi.ki_max": 200.0}
TIMEOUT_S = 5.0  # bounded waits: an answer normally comes within milliseconds
# The README's DID table, transcribed for udsoncan (raw integers: the tests apply the scale).
CODECS: dict[int, Any] = {
    0xF186: udsoncan.DidCodec(">B"), 0xF18C: udsoncan.AsciiCodec(20),
    0xF195: udsoncan.AsciiCodec(20), 0xFD00: udsoncan.DidCodec(">I"),
    0xFD01: udsoncan.DidCodec(">B"), 0xFD02: udsoncan.DidCodec(">B"),
    0xFD03: udsoncan.DidCodec(">i"), 0xFD04: udsoncan.DidCodec(">I"),
    0xFD05: udsoncan.DidCodec(">I"), 0xFD06: udsoncan.DidCodec(">I"),
    0xFD07: udsoncan.DidCodec(">I"), 0xFD10: udsoncan.DidCodec(">I"),
    0xFD11: udsoncan.DidCodec(">H"), 0xFD12: udsoncan.DidCodec(">H"),
    **{number: udsoncan.DidCodec(">I") for number in range(0xFD20, 0xFD27)},
}
_channels = itertools.count()


class Clock:
    """The server's time, moved by the test."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds


def live_values(**changes: Any) -> LiveValues:
    values = dict(time_s=13.5, case=2, mode=3, vehicle_speed_kmh=20.25, sliding_surface=-1.25,
                  fuzzy_kp=12.5, fuzzy_ki=60.0, lateness_p99_us=420.0, overruns=2,
                  clutch_slipping=False)
    return LiveValues(**{**values, **changes})


@dataclass
class Bench:
    """The server side: what a node would build, plus what the test observes."""

    dbc: Dbc
    clock: Clock = field(default_factory=Clock)
    applied: list[dict[str, float]] = field(default_factory=list)
    resets: list[int] = field(default_factory=list)
    _reset_seen: threading.Condition = field(default_factory=threading.Condition)

    def __post_init__(self) -> None:
        self.catalog = build_catalog(self.dbc)
        self.table = dtc_table(self.dbc)
        self.memory = FaultMemory(self.table)
        self.live = LiveBoard()
        self.calibration = Calibration(self.catalog.writable, INITIAL,
                                       lambda changes: self.applied.append(dict(changes)))
        self.server = UdsServer(self.catalog, Identity.of(self.dbc, SERIAL), self.live,
                                self.memory, self.calibration, SecurityAccess(SECRET))

    def on_reset(self, reset_type: int) -> None:
        """The node's callback, from the endpoint's thread."""
        with self._reset_seen:
            self.resets.append(reset_type)
            self._reset_seen.notify_all()

    def wait_resets(self, count: int) -> list[int]:
        """The reset types signalled, once there are `count` (bounded wait)."""
        with self._reset_seen:
            self._reset_seen.wait_for(lambda: len(self.resets) >= count, TIMEOUT_S)
            return list(self.resets)

    def code(self, name: str) -> int:
        return next(dtc.code for dtc in self.table if dtc.name == name)

    def context(self, **changes: Any) -> FaultContext:
        return FaultContext(**{"time_s": 12.34, "mode": 3, "vehicle_speed_kmh": 19.5,
                               **changes})


def bus_pair(interface: str) -> tuple[can.BusABC, can.BusABC]:
    """Two handles on one bus: the ECU's diagnostic handle and the tester's."""
    if interface == "virtual":
        args = argparse.Namespace(interface="virtual", channel=f"diag-{next(_channels)}",
                                  bus_kwargs=None)
    else:
        args = argparse.Namespace(interface="udp_multicast", channel=None,
                                  bus_kwargs={"port": free_udp_port()})
    server_bus, _ = open_bus(args, SERVER_RECEIVE_IDS)
    tester_bus, _ = open_bus(args, [0x7E8])
    return server_bus, tester_bus


class UdsTester:
    """udsoncan on its own bus handle, physical (0x7E0) or functional (0x7DF) requests."""

    def __init__(self, bus: can.BusABC, txid: int = 0x7E0) -> None:
        self.notifier = can.Notifier(bus, [], timeout=0.05)
        address = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=txid, rxid=0x7E8)
        stack = isotp.NotifierBasedCanStack(bus, self.notifier, address=address,
                                            params={"tx_padding": 0xCC, "blocksize": 0})
        config = dict(udsoncan.configs.default_client_config)
        config.update(data_identifiers=CODECS, request_timeout=TIMEOUT_S, p2_timeout=TIMEOUT_S,
                      use_server_timing=False, extended_data_size=1,
                      security_algo=lambda level, seed, params: key_for(SECRET, seed))
        self.client = Client(PythonIsoTpConnection(stack), config=config)
        self.client.open()

    def raw_bytes(self, payload: bytes) -> bytes:
        """Send bytes as they are (a malformed request, too); the answer's bytes."""
        self.client.conn.send(payload)
        return bytes(self.client.conn.wait_frame(timeout=TIMEOUT_S, exception=True))

    def raw(self, payload: bytes) -> udsoncan.Response:
        return udsoncan.Response.from_payload(self.raw_bytes(payload))

    def close(self) -> None:
        self.client.close()
        self.notifier.stop()


@dataclass
class Link:
    bench: Bench
    endpoint: Serving
    tester: UdsTester
    buses: tuple[can.BusABC, can.BusABC]

    @property
    def client(self) -> Client:
        return self.tester.client


def open_link(bench: Bench, interface: str) -> Link:
    server_bus, tester_bus = bus_pair(interface)
    endpoint = serve(server_bus, bench.server, on_reset=bench.on_reset, clock=bench.clock)
    return Link(bench, endpoint, UdsTester(tester_bus), (server_bus, tester_bus))


def close_link(link: Link) -> None:
    link.tester.close()
    link.endpoint.stop()
    for bus in link.buses:
        bus.shutdown()


def refused(call: Callable[..., Any], *args: Any) -> int:
    """The negative response code udsoncan raised for `call(*args)`."""
    with pytest.raises(NegativeResponseException) as raised:
        call(*args)
    return int(raised.value.response.code)
