"""The ECU's event stream is where a DTC memory will hear of its faults: each condition an
event reports is a DTC of the ECU's table by name, and a memory subscribed to the stream sets
and clears them. The adapter here is the whole of the subscription. (The node's own fault
memory is fed by its monitors from the receivers' state, ecu_node.diag.wiring, and tells
its DTCs on this stream: tests/diag/test_in_node.py.)"""

from __future__ import annotations

import argparse

import can
import pytest

from ecu_node.diag.fault_memory import FaultContext, FaultMemory
from ecu_node.node import EcuNode
from hevhil.canio.bus import free_udp_port
from hevhil.canio.inbox import BusReader
from hevhil.config import load_config
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds import dtcs
from hevhil.runtime.events import Event
from hevhil.runtime.nodes import Started, node_events

DBC, CONFIG = load_dbc(), load_config()
MS = 1_000_000
SPEEDS = {"EngineSpeed": 0.0, "MotorSpeed": 1200.0, "VehicleSpeed": 20.0, "ClutchState": 0}
TORQUES = {"ClutchTorque": 0.0, "LoadTorque": 20.0, "VehicleAccel": 0.3}


class DtcSubscriber:
    """Subscribed with `events.subscribe(DtcSubscriber(memory, table))`: each event's
    conditions are DTC names; `failed` is the test result (an `ended` burst failed and passes
    again by the time it is told)."""

    def __init__(self, memory: FaultMemory, table: tuple[dtcs.DtcDef, ...]) -> None:
        self.memory, self.codes = memory, {d.name: d.code for d in table}
        self.unknown: set[str] = set()

    def __call__(self, event: Event) -> None:
        if event.failed is None:
            return
        context = FaultContext(event.t_s or 0.0, 0, 0.0)
        for condition in event.conditions:
            code = self.codes.get(condition)
            if code is None:
                self.unknown.add(condition)
                continue
            self.memory.report(code, event.failed, context)
            if event.failed and event.ended:
                self.memory.report(code, False, context)


@pytest.fixture()
def ecu():  # noqa: ANN201
    channel = f"dtcs-{free_udp_port()}"
    with can.Bus(interface="virtual", channel=channel) as bus:
        events, kept = node_events("ECU")
        io = Started(DBC, CONFIG, bus, "virtual", BusReader(bus), argparse.Namespace(rejoin=False),
                     events=events, event_log=kept)
        now = [0]
        yield io, EcuNode(io, "III", realtime=True, peer_timeout_s=10.0, clock=lambda: now[0]), now


def test_a_memory_subscribed_to_the_stream_sets_and_clears_the_ecus_dtcs(ecu) -> None:  # noqa: ANN001
    io, node, now = ecu
    table = dtcs.dtc_table(DBC)
    memory = FaultMemory(table)
    subscriber = DtcSubscriber(memory, table)
    io.events.subscribe(subscriber)
    torques, speeds = Encoder(DBC, "PLANT_Torques"), Encoder(DBC, "PLANT_Speeds")
    for k in range(510):
        now[0] = (2 * k + (60 if k >= 500 else 0)) * MS  # a 60 ms gap at step 500
        for encoder, signals, step in ((torques, TORQUES, None), (speeds, SPEEDS, k)):
            frame = encoder.encode(signals, step)
            frame.timestamp = now[0] / 1e9
            node.handle(now[0], frame)
    assert subscriber.unknown == set()
    names = {d.code: d.name for d in table}
    failed_once = {names[code] for code, _ in memory.matching(dtcs.TEST_FAILED_SINCE_LAST_CLEAR)}
    assert failed_once == {"safe_state", "PLANT_Torques.timeout", "PLANT_Speeds.timeout"}
    for code in (c for c, name in names.items() if name in failed_once):
        assert not memory.status(code) & dtcs.TEST_FAILED  # recovered: passing again


def test_every_condition_the_ecus_events_report_is_a_dtc_of_its_table() -> None:
    names = {d.name for d in dtcs.dtc_table(DBC)}
    received = [m.name for m in DBC.received_by("ECU")]
    # the conditions the ECU's events carry (ecu_node.node, hevhil.runtime.watch and nodes)
    conditions = {"safe_state", "dbc_mismatch", "loop_overruns",
                  *(f"{m}.{check}" for m in received for check in ("timeout", "crc", "counter"))}
    assert conditions <= names
