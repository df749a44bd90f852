"""Each node's event lines, driven step by step with made-up times (no sleep, no real bus):
the plant's safe state on a command timeout and its way back, a status timeout, another DBC;
the ECU's safe state on late plant data, its re-synchronisation, a lost step count, the
plant's silence, a rejoin; how a run's end is told (stopped, ended in the safe state)."""

from __future__ import annotations

import argparse
import json
import signal
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from ecu_node.node import EcuNode
from hevhil.canio.bus import free_udp_port
from hevhil.canio.inbox import BusReader
from hevhil.canio.recording import open_log, sidecar_path
from hevhil.config import load_config
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.events import Kind, clock_time
from hevhil.runtime.node_cli import EXIT_SAFE_STATE
from hevhil.runtime.nodes import Started, node_events, run_to_summary
from hevhil.runtime.stop import Stopped
from plant_node.node import PlantNode

DBC, CONFIG = load_dbc(), load_config()
MS = 1_000_000
WALL = 1_700_000_000.0
AT = clock_time(WALL)
COMMAND = {"EngineTorqueReq": 0.0, "MotorTorqueReq": 40.0, "ClutchForceReq": 0.0,
           "StarterReq": 0, "IgnitionReq": 0, "DriveMode": 0}
STATUS = {"Case": 2, "PlantDataInvalid": 0, "DbcMismatch": 0, "SlidingVariable": 0.0,
          "EngineSpeedTarget": 0.0, "Overruns": 0}
TORQUES = {"ClutchTorque": 0.0, "LoadTorque": 20.0, "VehicleAccel": 0.3}
SPEEDS = {"EngineSpeed": 0.0, "MotorSpeed": 1200.0, "VehicleSpeed": 20.0, "ClutchState": 0}


@pytest.fixture()
def buses() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    """A node's bus and its peer's, one virtual channel (in process)."""
    channel = f"node-events-{free_udp_port()}"
    with can.Bus(interface="virtual", channel=channel) as own, \
            can.Bus(interface="virtual", channel=channel) as peer:
        yield own, peer


def started(bus: can.BusABC, node: str, **args: object) -> Started:
    events, kept = node_events(node)
    events.wall = lambda: WALL
    namespace = argparse.Namespace(**{"rejoin": False, **args})
    return Started(DBC, CONFIG, bus, "virtual", BusReader(bus), namespace, events=events,
                   event_log=kept)


def lines(io: Started) -> list[str]:
    return [event.line() for event in io.event_log.events]


# -- the plant ---------------------------------------------------------------------------------
def run_plant(own: can.BusABC, ecu: can.BusABC, ticks: int, silent: range,
              heartbeat_hash: int | None = None) -> Started:
    """The plant stepped `ticks` ms; the ECU answers every 2 ms but during `silent` (ticks)."""
    io = started(own, "PLANT")
    node = PlantNode(io, 10.0, n_control=ticks // 2)
    command, status = Encoder(DBC, "ECU_Command"), Encoder(DBC, "ECU_Status")
    beat = Encoder(DBC, "ECU_Heartbeat")
    for tick in range(ticks):
        if tick not in silent:
            if tick % 2 == 0:
                ecu.send(command.encode(COMMAND, step=tick // 2))
            if tick % 100 == 0:
                ecu.send(status.encode(STATUS))
            if tick == 0 and heartbeat_hash is not None:
                ecu.send(beat.encode({"DbcHash": heartbeat_hash, "ProtocolVersion": 1}))
        node.tick(tick, tick * MS)
    return io


def test_the_plants_command_timeout_is_one_line_and_its_way_back_another(buses) -> None:
    io = run_plant(*buses, 1600, silent=range(1000, 1500))
    told = lines(io)
    assert told[0] == (f"t=1.004 s ({AT}) ECU_Command timed out (3 cycles, last valid at 0.998 "
                       "s): safe state, torque ramp to 0 at 2000 Nm/s, clutch open")
    assert told[1] == (f"t=1.202 s ({AT}) ECU_Status timed out (3 cycles, last valid at 0.900 "
                       "s): status only: nothing is actuated from it")
    assert told[2] == (f"t=1.504 s ({AT}) ECU_Command valid again after 0.500 s in the safe "
                       "state: actuating the ECU's commands")
    kinds = [e.kind for e in io.event_log.events]
    assert kinds == [Kind.SAFE_STATE, Kind.RX_TIMEOUT, Kind.SAFE_STATE_LEFT]
    safe = io.event_log.events[0]
    assert safe.conditions == ("safe_state", "ECU_Command.timeout") and safe.failed is True


def test_another_dbc_on_the_ecu_is_one_line_and_the_plant_refuses_at_once(buses) -> None:
    io = run_plant(*buses, 20, silent=range(0), heartbeat_hash=DBC.hash32 ^ 0x10)
    mismatch, refused = io.event_log.events[:2]
    assert mismatch.line() == (f"t=0.000 s ({AT}) ECU_Heartbeat DbcHash {DBC.hash32 ^ 0x10:08x}"
                               f" is not ours ({DBC.hash32:08x}, {DBC.path}): another DBC: "
                               "refusing to actuate")
    assert refused.kind is Kind.SAFE_STATE and refused.cause == (
        "refused: the ECU runs another DBC (its heartbeat's DbcHash)")


# -- the ECU -----------------------------------------------------------------------------------
class Ecu:
    """The ECU fed the plant's frames at made-up times: `step(k, now_ms)` sends step k."""

    def __init__(self, bus: can.BusABC, **args: object) -> None:
        self.now_ns = 0
        self.io = started(bus, "ECU", **args)
        self.node = EcuNode(self.io, "III", realtime=True, peer_timeout_s=10.0,
                            clock=lambda: self.now_ns)
        self.encoders = {n: Encoder(DBC, n) for n in ("PLANT_Torques", "PLANT_Speeds",
                                                      "PLANT_Heartbeat")}

    def send(self, name: str, signals: dict, step: int | None = None) -> None:
        frame = self.encoders[name].encode(signals, step)
        frame.timestamp = self.now_ns / 1e9  # the kernel's receive time
        self.node.handle(self.now_ns, frame)

    def step(self, k: int, now_ms: float) -> None:
        self.now_ns = round(now_ms * MS)
        self.send("PLANT_Torques", TORQUES)
        self.send("PLANT_Speeds", SPEEDS, step=k)

    def heartbeat(self) -> None:
        self.send("PLANT_Heartbeat", {"DbcHash": DBC.hash32, "ProtocolVersion": 1})


def test_late_plant_data_is_the_ecus_safe_state_then_a_resynchronised_mode(buses) -> None:
    ecu = Ecu(buses[0])
    for k in range(500):
        ecu.step(k, 2 * k)
    for k in range(500, 510):  # the plant was stalled 60 ms: its steps go on from where it was
        ecu.step(k, 2 * k + 60)
    told = lines(ecu.io)
    assert told == [
        f"t=1.000 s ({AT}) PLANT_Torques timed out (no frame for 62 ms, 3 cycles allowed): "
        "safe state: zero torque, clutch open, PlantDataInvalid set",
        f"t=1.004 s ({AT}) PLANT data valid again after 0.004 s in the safe state: mode "
        "re-synchronised to EV at 20.0 km/h"]


def test_a_long_loss_loses_the_step_count_until_two_heartbeats_give_it_back(buses) -> None:
    ecu = Ecu(buses[0])
    for k in range(400):
        ecu.step(k, 2 * k)
    for k in range(700, 1600):  # 600 ms of PLANT_Speeds lost: the Step may have wrapped
        ecu.step(k, 2 * k)
        if k % 500 == 0:
            ecu.heartbeat()  # sent right after that step's PLANT_Speeds
    kinds = [e.kind for e in ecu.io.event_log.events]
    assert kinds[:2] == [Kind.SYNC_LOST, Kind.SAFE_STATE]
    assert Kind.RESYNC in kinds and kinds[-1] is Kind.SAFE_STATE_LEFT
    lost, safe = ecu.io.event_log.events[:2]
    assert lost.cause.startswith("step count lost: the 8-bit Step may have wrapped unseen")
    assert safe.cause == "step count not known (waiting for the heartbeat phase)"
    resync = next(e for e in ecu.io.event_log.events if e.kind is Kind.RESYNC)
    assert resync.cause == "step count synchronised from the heartbeat phase: k=1500"


def test_a_silent_plant_is_told_once_while_the_ecu_waits(buses) -> None:
    ecu = Ecu(buses[0])
    for k in range(100):
        ecu.step(k, 2 * k)
    for ms in range(200, 300, 10):
        ecu.now_ns = ms * MS
        ecu.node.poll()
    (silent,) = ecu.io.event_log.events
    assert silent.kind is Kind.RX_TIMEOUT and silent.subject == "PLANT_Speeds"
    assert silent.cause == "timed out (3 cycles, last valid at 0.198 s)"
    assert silent.action.startswith("nothing to answer: the plant's own timeout takes it")


def test_an_ecu_that_rejoins_says_so_at_once(buses) -> None:
    ecu = Ecu(buses[0], rejoin=True)
    (event,) = ecu.io.event_log.events
    assert event.kind is Kind.RESTART and event.line() == (
        f"({AT}) ECU rejoining a run under way (--rejoin): safe state until two "
        "PLANT_Heartbeats give the step count")  # no simulated time: it does not know it yet


# -- how a run ends ----------------------------------------------------------------------------
def test_a_stopped_run_tells_it_writes_its_summary_and_closes_its_log(buses,
                                                                      tmp_path: Path) -> None:
    io = started(buses[0], "PLANT")
    io.recorder = open_log(tmp_path / "run.log", dbc=DBC, role="plant")
    summary = tmp_path / "summary.json"

    def stopped() -> None:
        raise Stopped(signal.SIGTERM)

    with pytest.raises(Stopped):
        run_to_summary(io, stopped, lambda: {"ended_in_safe_state": False}, summary,
                       lambda _: None)
    (event,) = io.event_log.events
    assert event.line() == (f"({AT}) run stopped by SIGTERM: summary written, log closed (exit "
                            "status 143)")
    written = json.loads(summary.read_text())
    assert written["exit_status"] == 143 and written["event_counts"] == {"stopped": 1}
    ended = json.loads(sidecar_path(tmp_path / "run.log").read_text())["ended"]
    assert ended["exit_status"] == 143 and ended["ended_in_safe_state"] is False


def test_a_run_that_ends_in_the_safe_state_says_so_and_its_sidecar_too(buses,
                                                                       tmp_path: Path) -> None:
    io = started(buses[0], "PLANT")
    io.recorder = open_log(tmp_path / "run.blf", dbc=DBC, role="plant")
    status = run_to_summary(io, lambda: None, lambda: {"ended_in_safe_state": True}, None,
                            lambda _: None)
    assert status == EXIT_SAFE_STATE
    (event,) = io.event_log.events
    assert event.kind is Kind.ENDED and event.line() == (f"({AT}) run ended in the safe state: "
                                                          "exit status 3")
    ended = json.loads(sidecar_path(tmp_path / "run.blf").read_text())["ended"]
    assert ended["ended_in_safe_state"] is True and ended["exit_status"] == 3
    assert ended["event_counts"] == {"ended": 1} and "ended_utc" in ended
