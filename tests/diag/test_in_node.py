"""The diagnostics inside the ECU node's loop, in-process and on made-up times: an EcuNode in
lockstep fed the plant's frames by hand, its UDS server on a `virtual` bus, a tester sending raw
ISO-TP single frames on it. Each request is answered by the poll after the next command, so
every answer is read right after the step that served it (no thread, no wait but a bounded
recv)."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from dataclasses import dataclass

import can
import pytest

from ecu_node.__main__ import main as ecu_main
from ecu_node.diag.diagnostics import Diagnostics
from ecu_node.diag.wiring import LoopDiagnostics
from ecu_node.node import EcuNode
from hevhil.canio.bus import free_udp_port
from hevhil.canio.inbox import BusReader
from hevhil.config import load_config
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds import dtcs
from hevhil.protocol.uds.catalog import build_catalog
from hevhil.protocol.uds.security import Secret, key_for
from hevhil.runtime.events import Kind
from hevhil.runtime.fault_plan import corrupt
from hevhil.runtime.nodes import Started, node_events

DBC, CONFIG = load_dbc(), load_config()
CATALOG = build_catalog(DBC)
SECRET = b"the node test's secret"
SPEEDS = {"EngineSpeed": 0.0, "MotorSpeed": 1200.0, "VehicleSpeed": 20.0, "ClutchState": 0}
TORQUES = {"ClutchTorque": 0.0, "LoadTorque": 20.0, "VehicleAccel": 0.3}
STATUS_STEPS = DBC.cycle_ns("ECU_Status") // DBC.control_period_ns  # the monitors' cycle
ANSWER_S = 2.0  # bound on reading an answer the node already sent
CRC_DTC = next(d for d in dtcs.dtc_table(DBC) if d.name == "PLANT_Speeds.crc")


@dataclass
class Bench:
    node: EcuNode
    diag: Diagnostics
    tester: can.BusABC
    io: Started
    k: int = 0

    def __post_init__(self) -> None:
        self.encoders = Encoder(DBC, "PLANT_Torques"), Encoder(DBC, "PLANT_Speeds")

    def step(self, n: int = 1, bad_crc: bool = False) -> None:
        """n control steps of the plant's frames (with a bad-CRC copy of each PLANT_Speeds)."""
        torques, speeds = self.encoders
        for _ in range(n):
            frames = [torques.encode(TORQUES), speeds.encode(SPEEDS, self.k % DBC.step_modulo)]
            if bad_crc:
                frames.insert(1, corrupt(frames[1], "crc", DBC))
            for frame in frames:
                self.node.handle(0, frame)
            self.k += 1

    def request(self, *payload: int) -> bytes:
        """One single-frame request, served by the next control step; the answer's payload."""
        data = bytes([len(payload), *payload]).ljust(8, b"\xcc")
        self.tester.send(can.Message(arbitration_id=0x7E0, data=data, is_extended_id=False))
        self.step()
        answer = self.tester.recv(ANSWER_S)
        assert answer is not None and answer.arbitration_id == 0x7E8, self.diag.summary()
        assert answer.data[0] <= 7, f"not a single frame: {answer}"
        return bytes(answer.data[1:1 + answer.data[0]])

    def unlock(self) -> None:
        assert self.request(0x10, 0x03)[:2] == b"\x50\x03"
        seed = self.request(0x27, 0x01)[2:]
        assert self.request(0x27, 0x02, *key_for(SECRET, seed)) == b"\x67\x02"

    def events(self, kind: Kind) -> list:
        return [e for e in self.io.event_log.events if e.kind is kind]


@pytest.fixture()
def bench() -> Iterator[Bench]:
    channel = f"in-node-{free_udp_port()}"
    with can.Bus(interface="virtual", channel=channel) as bus, \
            can.Bus(interface="virtual", channel=f"{channel}-diag") as diag_bus, \
            can.Bus(interface="virtual", channel=f"{channel}-diag") as tester:
        events, kept = node_events("ECU")
        io = Started(DBC, CONFIG, bus, "virtual", BusReader(bus), argparse.Namespace(rejoin=False),
                     events=events, event_log=kept)
        now = [0]
        node = EcuNode(io, "III", realtime=False, peer_timeout_s=10.0, clock=lambda: now[0])
        diag = Diagnostics.create(DBC, "node-test", Secret(SECRET, "test"),
                                  node.ecu.calibration(), lambda c: node.ecu.calibrate(c))
        diag.attach(diag_bus)
        node.diagnose(LoopDiagnostics(diag, DBC, io.events))
        yield Bench(node, diag, tester, io)


def did(name: str) -> tuple[int, int]:
    number = CATALOG.by_name(name).number
    return number >> 8, number & 0xFF


def test_the_live_values_are_the_steps_own(bench: Bench) -> None:
    bench.step(10)  # (answers of one frame: the tester here sends no flow control)
    answer = bench.request(0x22, *did("case"), *did("mode"))
    assert answer[:3] == bytes([0x62, *did("case")]) and answer[3] == DBC.case_code("III")
    assert answer[4:6] == bytes(did("mode")) and answer[6] == int(bench.node.ecu.mode)
    answer = bench.request(0x22, *did("ecu_time"))  # the step before the one that served it
    assert CATALOG.by_name("ecu_time").decode(answer[3:]) == pytest.approx(11 * 0.002)


def test_a_calibration_write_needs_security_and_takes_effect_at_the_next_step(
        bench: Bench) -> None:
    bench.step(5)
    chi = CATALOG.by_name("smc.chi")
    write = (0x2E, *did("smc.chi"), *chi.encode(120.5))
    assert bench.request(*write) == bytes([0x7F, 0x2E, 0x7F])  # default session: 0x7F
    assert bench.request(0x10, 0x03)[:2] == b"\x50\x03"
    assert bench.request(*write) == bytes([0x7F, 0x2E, 0x33])  # no security access
    bench.unlock()
    configured = bench.node.ecu.cal.smc.surface.chi
    assert bench.request(*write) == bytes([0x6E, *did("smc.chi")])
    assert bench.node.ecu.cal.smc.surface.chi == configured  # queued, not yet in effect
    bench.step()
    ecu = bench.node.ecu
    assert ecu.smc.params.surface.chi == ecu.gp_smc.params.smc.surface.chi == 120.5
    assert ecu.gp_smc.surface.params.chi == 120.5
    read = bench.request(0x22, *did("smc.chi"))
    assert chi.decode(read[3:]) == pytest.approx(120.5)


def test_bad_crc_frames_set_a_dtc_told_once_and_a_tester_clears_it(bench: Bench) -> None:
    bench.step(STATUS_STEPS)  # the plant heard: the monitors run
    for _ in range(2):  # failing, passing and failing again: one DTC, told once
        bench.step(STATUS_STEPS, bad_crc=True)
        bench.step(2 * STATUS_STEPS)  # a monitoring cycle with no bad frame in it
    status = bench.diag.memory.status(CRC_DTC.code)
    assert status & dtcs.CONFIRMED and not status & dtcs.TEST_FAILED  # passing again
    assert bench.diag.memory.occurrences(CRC_DTC.code) == 2
    # (0.7 s of steps: within the allowance for PLANT_Status's first frame, not sent here)
    assert bench.diag.summary()["dtcs"] == {"U10B1-83": status}
    (told,) = bench.events(Kind.DTC_SET)
    assert told.subject == CRC_DTC.text == "U10B1-83" and told.data["name"] == "PLANT_Speeds.crc"
    listed = bench.request(0x19, 0x02, dtcs.FAILED_MASK)
    assert CRC_DTC.code.to_bytes(3, "big") in listed
    assert bench.request(0x14, 0xFF, 0xFF, 0xFF) == b"\x54"
    (cleared,) = bench.events(Kind.DTC_CLEARED)
    assert cleared.data["dtcs"] == ["U10B1-83"]
    assert bench.request(0x19, 0x02, dtcs.FAILED_MASK) == bytes([0x59, 0x02, 0x7F])
    assert bench.node.summary("lockstep", "III")["diagnostics"]["dtcs_told"] == 1


def test_ecu_reset_rebuilds_the_ecu_logic_and_keeps_the_fault_memory(bench: Bench) -> None:
    bench.step(STATUS_STEPS)
    bench.step(STATUS_STEPS, bad_crc=True)
    bench.unlock()
    before = bench.node.ecu
    configured = before.cal.smc.surface.chi
    chi = CATALOG.by_name("smc.chi")
    assert bench.request(0x2E, *did("smc.chi"), *chi.encode(configured + 1))[0] == 0x6E
    bench.step()
    assert bench.node.ecu.cal.smc.surface.chi == configured + 1
    assert bench.request(0x11, 0x01) == b"\x51\x01"
    after = bench.node.ecu
    assert after is not before and bench.node.guard.ecu is after
    assert after.cal.smc.surface.chi == configured  # writes live in RAM
    (restart,) = bench.events(Kind.RESTART)
    assert restart.cause == "logic restarted by a UDS ECUReset (hard)"
    assert "resuming in EV" in restart.action
    assert bench.diag.memory.status(CRC_DTC.code) & dtcs.CONFIRMED  # kept across the reset
    assert bench.request(0x22, *did("active_session"))[3] == 0x01  # back in default
    sent = bench.node.tx.sent["ECU_Command"]
    bench.step(3)
    assert bench.node.tx.sent["ECU_Command"] == sent + 3  # it answers the plant on
    assert bench.node.summary("lockstep", "III")["diagnostics"]["ecu_resets"] == 1


def test_an_unreadable_secret_file_is_one_line_and_exit_status_2(
        tmp_path, capsys: pytest.CaptureFixture[str]) -> None:  # noqa: ANN001
    missing = tmp_path / "no-such-secret"
    status = ecu_main(["-i", "virtual", "--channel", f"secret-{free_udp_port()}", "--clock",
                       "lockstep", "--uds-secret-file", str(missing), "--peer-timeout", "1"])
    err = capsys.readouterr().err
    assert status == 2
    assert err.strip().splitlines()[-1] == (f"ecu: error: --uds-secret-file {missing}: cannot "
                                            "read: No such file or directory")
