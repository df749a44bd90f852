"""The receiver watch on made-up times: a timeout and its recovery, the peer lost and back, a
gated message left to its guard, rejected frames one line per burst, overruns the same."""

from __future__ import annotations

from collections import Counter

import can
import pytest

from hevhil.protocol.codec import Decoder, Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.events import Events, Kind
from hevhil.runtime.fault_plan import corrupt
from hevhil.runtime.watch import LONGEST_NS, QUIET_NS, Burst, OverrunWatch, ReceiveWatch

DBC = load_dbc()
MS = 1_000_000
STATUS = {"Case": 2, "PlantDataInvalid": 0, "DbcMismatch": 0, "SlidingVariable": 0.0,
          "EngineSpeedTarget": 0.0, "Overruns": 0}
HEARTBEAT = {"DbcHash": DBC.hash32, "ProtocolVersion": DBC.protocol_version}


class Plant:
    """The plant's receiver and watch, fed the ECU's frames at made-up times (ns)."""

    def __init__(self) -> None:
        self.events = Events("plant", wall=lambda: 0.0)
        self.seen: list = []
        self.events.subscribe(self.seen.append)
        self.rx = Decoder(DBC, "PLANT")
        self.watch = ReceiveWatch(self.rx.states, self.events, peer="ECU",
                                  heartbeat="ECU_Heartbeat", gated={"ECU_Command"},
                                  actions={"ECU_Status": "status only"},
                                  ignored=self.rx.ignored, peer_lost_action="acting alone")
        self.encoders = {n: Encoder(DBC, n) for n in ("ECU_Status", "ECU_Heartbeat",
                                                      "ECU_Command")}

    def send(self, name: str, signals: dict, now_ns: int, bad: str | None = None) -> None:
        frame = self.encoders[name].encode(signals, step=0 if name == "ECU_Command" else None)
        self.rx.decode(corrupt(frame, bad, DBC) if bad else frame, now_ns)

    def poll(self, now_ns: int) -> None:
        self.watch.poll(now_ns, now_ns / 1e9)

    def kinds(self) -> list[Kind]:
        return [e.kind for e in self.seen]


def status_every_100_ms(plant: Plant, start_ms: int, end_ms: int) -> None:
    for ms in range(start_ms, end_ms, 100):
        plant.send("ECU_Status", STATUS, ms * MS)
        plant.poll(ms * MS)


def test_a_message_that_stops_is_one_timeout_line_then_one_line_when_valid_again() -> None:
    plant = Plant()
    status_every_100_ms(plant, 0, 1000)
    for ms in range(1000, 1400, 10):  # silence: 3 cycles of 100 ms pass at 1200 ms
        plant.poll(ms * MS)
    timeout = plant.seen[0]
    assert timeout.kind is Kind.RX_TIMEOUT and timeout.subject == "ECU_Status"
    assert timeout.t_s == pytest.approx(1.210)
    assert timeout.line().endswith(") ECU_Status timed out (3 cycles, last valid at 0.900 s): "
                                   "status only")
    assert timeout.conditions == ("ECU_Status.timeout",) and timeout.failed is True
    status_every_100_ms(plant, 1400, 1800)  # three good frames recover it
    assert plant.kinds() == [Kind.RX_TIMEOUT, Kind.RX_RECOVERED]
    back = plant.seen[1]
    assert back.cause.startswith("valid again after ") and back.failed is False


def test_the_peers_heartbeat_timing_out_is_the_peer_lost_and_coming_back_the_peer_back() -> None:
    plant = Plant()
    for s in range(0, 3):
        plant.send("ECU_Heartbeat", HEARTBEAT, s * 1000 * MS)
        plant.poll(s * 1000 * MS)
    for ms in range(2000, 5500, 100):
        plant.poll(ms * MS)
    lost = plant.seen[0]
    assert lost.kind is Kind.PEER_LOST and lost.subject == "ECU"
    assert lost.cause == "lost: ECU_Heartbeat timed out (3 cycles, last valid at 2.000 s)"
    assert lost.action == "acting alone"
    for s in range(6, 9):
        plant.send("ECU_Heartbeat", HEARTBEAT, s * 1000 * MS)
        plant.poll(s * 1000 * MS)
    assert plant.kinds() == [Kind.PEER_LOST, Kind.PEER_BACK]
    assert plant.seen[1].cause.startswith("back: ECU_Heartbeat valid again after ")


def test_a_gated_message_is_left_to_its_guard_but_its_rejects_are_told() -> None:
    plant = Plant()
    command = {"EngineTorqueReq": 0.0, "MotorTorqueReq": 0.0, "ClutchForceReq": 0.0,
               "StarterReq": 0, "IgnitionReq": 0, "DriveMode": 0}
    for ms in range(0, 20, 2):
        plant.send("ECU_Command", command, ms * MS)
        plant.poll(ms * MS)
    for ms in range(20, 100, 2):
        plant.poll(ms * MS)  # timed out: the guard's safe-state event tells it, not the watch
    assert plant.seen == []
    plant.send("ECU_Command", command, 100 * MS, bad="crc")
    plant.poll(100 * MS)
    plant.poll(100 * MS + QUIET_NS)
    assert plant.kinds() == [Kind.REJECTED]


def test_rejected_frames_are_one_line_per_burst_with_the_count_and_the_kinds() -> None:
    plant = Plant()
    status_every_100_ms(plant, 0, 500)
    other = Encoder(DBC, "ECU_Status")  # the bad frames' own counter: the good one goes on
    for i in range(12):  # a burst: twelve bad CRCs, 1 ms apart
        plant.rx.decode(corrupt(other.encode(STATUS), "crc", DBC), (500 + i) * MS)
        plant.poll((500 + i) * MS)
    frame = other.encode(STATUS)
    plant.rx.decode(can.Message(arbitration_id=frame.arbitration_id, data=frame.data[:4],
                                is_extended_id=False), 520 * MS)  # and one that is too short
    plant.poll(520 * MS)
    assert plant.seen == []  # not yet: the burst goes on
    status_every_100_ms(plant, 600, 800)  # good frames again: the burst is over once quiet
    plant.poll(520 * MS + QUIET_NS)
    (burst,) = plant.seen
    assert burst.kind is Kind.REJECTED and burst.subject == "ECU_Status"
    assert burst.cause == "13 frames rejected since t=0.500 s (crc 12, dlc 1)"
    assert burst.conditions == ("ECU_Status.crc",)  # the DTC table has no DLC code
    assert burst.ended and burst.data["counts"] == {"crc": 12, "dlc": 1}


def test_a_flood_of_rejects_is_told_once_a_second_while_it_goes_on() -> None:
    plant = Plant()
    status_every_100_ms(plant, 0, 300)
    start = 300 * MS
    for i in range(2500):  # 2.5 s of bad frames every ms
        now = start + i * MS
        plant.send("ECU_Status", STATUS, now, bad="crc")
        plant.poll(now)
    told = [e for e in plant.seen if e.kind is Kind.REJECTED]
    assert len(told) == 2500 * MS // LONGEST_NS
    assert all(not e.ended and e.cause.endswith(", still coming)") for e in told)


def test_frames_that_are_no_message_of_ours_are_a_burst_of_their_own() -> None:
    plant = Plant()
    plant.rx.ignored.update({"unknown_id": 40, "extended_id": 2})
    plant.poll(0)
    plant.poll(QUIET_NS)
    (burst,) = plant.seen
    assert burst.subject == "other frames" and burst.action == "ignored"
    assert burst.cause == "42 frames rejected since t=0.000 s (extended_id 2, unknown_id 40)"


def test_a_burst_is_due_once_quiet_or_once_it_went_on_too_long() -> None:
    burst = Burst(quiet_ns=10, longest_ns=100)
    burst.add({"crc": 1}, 0, 0.0)
    assert burst.due(9) is None
    report = burst.due(10)
    assert report is not None and report.ended and report.counts == Counter(crc=1)
    assert burst.due(1000) is None  # told: nothing left
    for now in range(0, 100, 5):
        burst.add({"crc": 1}, 1000 + now, 0.0)
        assert burst.due(1000 + now) is None
    going = burst.due(1100)
    assert going is not None and not going.ended and going.total == 20


@pytest.mark.parametrize("late", [1, 7])
def test_overruns_are_one_line_per_burst(late: int) -> None:
    events, seen = Events("plant", wall=lambda: 0.0), []
    events.subscribe(seen.append)
    watch = OverrunWatch(events, "run back to back")
    watch.poll(late, 10 * MS, 0.010)
    watch.poll(late, 10 * MS + QUIET_NS, 0.26)
    (event,) = seen
    assert event.kind is Kind.OVERRUNS and event.conditions == ("loop_overruns",)
    many = late > 1
    assert event.cause == (f"{late} step{'s' if many else ''} a period or more late "
                           f"{'since' if many else 'at'} t=0.010 s")
    assert event.data == {"overruns": late}
