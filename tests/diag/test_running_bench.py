"""UDS on a running bench: the ECU node's server in a real-time case III run, as any tester
sees it.

The two nodes run as real processes on a udp_multicast port of their own. The tester is the
ecosystem's, not hevhil's: udsoncan's client over can-isotp on a python-can bus opened here
(the DID codecs transcribed from the README's table in uds_bench, the key computed with hmac
from the secret file the ECU was given). Rates are measured where they matter, at the
receivers, from each node's own frame log (--log), as tests/faults/test_bus_faults.py does.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, TypeVar

import pytest
from support.procs import ROOT, bus_flags, child
from support.uds_tester import open_tester
from uds_bench import CODECS
from udsoncan.client import Client
from udsoncan.exceptions import NegativeResponseException, TimeoutException

from hevhil.canio import bus as hbus
from hevhil.canio.bus import free_udp_port
from hevhil.canio.recording import read_log
from hevhil.harness.supervisor import Child
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.node_cli import EXIT_OK, EXIT_SAFE_STATE

DBC = load_dbc()
SECRET = b"the running bench's own secret"
START_S = 60  # a node process's start-up on a busy host
ANSWER_S = 2.0  # udsoncan's bound on each answer (P2 is 50 ms; a busy host stalls for longer)
ASKS = 5  # a tester asks again when an answer does not come: a stalled host (10 s at load 10)
DTC_SEEN_S = 10.0  # the injection's end to a listed DTC: the monitors run every 100 ms
CYCLE_S = DBC.control_period_ns / 1e9
ECU_COMMAND, PLANT_SPEEDS = (DBC.message(n).frame_id for n in ("ECU_Command", "PLANT_Speeds"))
NAMES = {ECU_COMMAND: "ECU_Command", PLANT_SPEEDS: "PLANT_Speeds"}
CRC_DTC = 0xD0B183  # U10B1-83, PLANT_Speeds: E2E CRC wrong (README, DTC table)
FAILED = 0x2D  # testFailed, pendingDTC, confirmedDTC, testFailedSinceLastClear
SIGMA, ECU_TIME, CASE, SESSION = 0xFD22, 0xFD10, 0xFD01, 0xF186
T = TypeVar("T")
REQUESTS_PER_S, LOAD_REQUESTS = 50, 150  # the tester's load: 3 s of reads at 50 requests/s


def nodes(tmp_path: Path, port: int, duration: str) -> tuple[Child, Child]:
    """The ECU (given the secret) then the plant, real-time, each logging what it receives."""
    secret = tmp_path / "uds-secret"
    secret.write_bytes(SECRET + b"\n")
    common = [*bus_flags(port), "--clock", "realtime", "--case", "III", "--duration", duration]
    ecu = child("ecu_node", *common, "--summary", str(tmp_path / "ecu.json"),
                "--log", str(tmp_path / "ecu.log"), "--uds-secret-file", str(secret))
    plant = child("plant_node", *common, "--summary", str(tmp_path / "plant.json"),
                  "--log", str(tmp_path / "plant.log"))
    return ecu, plant


def uds_client(port: int) -> AbstractContextManager[Client]:
    """The tester on a bus of its own: python-can's udp_multicast bus as the nodes open
    theirs, host-local, the answer ID filtered in the kernel and a deep receive buffer, so a
    busy test process loses nothing."""
    bus, _ = hbus.open_bus(argparse.Namespace(interface="udp_multicast", channel=None,
                                              bus_kwargs={"port": port}), [0x7E8])
    return open_tester(bus, CODECS, SECRET, ANSWER_S)


class Patient:
    """`ask(request)`: the request's answer, asked again up to ASKS times when none comes (as
    testers do); the repeats counted for the assertions' messages."""

    def __init__(self) -> None:
        self.repeats = 0

    def __call__(self, request: Callable[[], T]) -> T:
        for attempt in range(ASKS):
            try:
                return request()
            except TimeoutException:
                if attempt == ASKS - 1:
                    raise
                self.repeats += 1
        raise AssertionError("unreachable")


def plain(value: Any) -> Any:
    """udsoncan's DidCodec decodes to a tuple of struct fields: one field, one value."""
    return value[0] if isinstance(value, tuple) and len(value) == 1 else value


def read(client: Client, did: int) -> Any:
    return plain(client.read_data_by_identifier_first(did))


def failed_dtcs(client: Client) -> set[int]:
    return {dtc.id for dtc in client.get_dtc_by_status_mask(FAILED).service_data.dtcs}


def finish(*children: Child) -> None:
    """Both nodes ended as planned: 0, or 3 when a stall of the busy host left one in its safe
    state at the very end (its figures are all there; tests/faults holds the safe states)."""
    try:
        for each in children:
            assert each.wait(120) in (EXIT_OK, EXIT_SAFE_STATE), each.lines[-8:]
    finally:
        for each in children:
            each.kill()


def read_json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


@pytest.mark.slow
def test_a_tester_reads_clears_and_calibrates_while_a_realtime_case_iii_run_goes_on(
        tmp_path: Path) -> None:
    port = free_udp_port()
    # Armed before the nodes start: its plan puts the bad-CRC frames 6 s into the run (a
    # process started mid-run would take seconds to start on a busy host).
    injector = child("hevhil.cli", "inject", *bus_flags(port), "--plan",
                     str(ROOT / "faults" / "bad_crc_speeds.yaml"), "--wait-for", "PLANT_Speeds")
    injector.wait_for("inject: bus", START_S)
    ecu, plant = nodes(tmp_path, port, "15")  # the slip begins at 13.6 s
    try:
        ecu.wait_for("UDS diagnostics on", START_S)
        plant.wait_for("plant: t=1 s", START_S)
        ask = Patient()
        with uds_client(port) as client:
            assert CRC_DTC not in ask(lambda: failed_dtcs(client))  # before the injection
            ids = ask(lambda: client.read_data_by_identifier(
                [0xF195, 0xF18C, SESSION, 0xFD00, CASE]))
            values = {did: plain(v) for did, v in ids.service_data.values.items()}
            assert values[0xF195].strip() and values[0xF18C].strip()
            assert values[SESSION] == 1 and values[0xFD00] == DBC.hash32
            assert values[CASE] == DBC.case_code("III")
            # Calibration: refused without security access, accepted with it (before the slip).
            sigma = ask(lambda: read(client, SIGMA))
            ask(lambda: client.change_session(3))
            with pytest.raises(NegativeResponseException) as refused:
                ask(lambda: client.write_data_by_identifier(SIGMA, sigma + 1))
            assert refused.value.response.code == 0x33  # securityAccessDenied
            ask(lambda: client.unlock_security_access(1))
            assert ask(lambda: client.write_data_by_identifier(SIGMA, sigma + 1)).positive
            assert ask(lambda: read(client, SIGMA)) == sigma + 1  # in effect
            # Bad-CRC frames on the bus: the DTC appears, and a clear removes it.
            ask(lambda: client.change_session(1))
            assert injector.wait(START_S) == 0, injector.lines[-5:]
            seen = threading.Event()
            deadline = time.monotonic() + DTC_SEEN_S
            while not seen.is_set() and time.monotonic() < deadline:
                if CRC_DTC in ask(lambda: failed_dtcs(client)):
                    seen.set()
            assert seen.is_set(), f"U10B1-83 not listed within {DTC_SEEN_S:g} s"
            assert ask(lambda: client.clear_dtc(0xFFFFFF)).positive
            assert CRC_DTC not in ask(lambda: failed_dtcs(client))
        finish(plant, ecu)
    finally:
        for each in (ecu, plant, injector):
            each.kill()
    ecu_sum, plant_sum = read_json(tmp_path / "ecu.json"), read_json(tmp_path / "plant.json")
    assert plant_sum["plant_steps"] == 15_000 and ecu_sum["control_steps"] == 7500
    metrics = plant_sum["metrics"]
    assert metrics["slip_start_s"] is not None and metrics["max_jerk"] < 10.0, metrics
    assert ecu_sum["bus"]["messages"]["PLANT_Speeds"]["crc"] > 0
    diagnostics = ecu_sum["diagnostics"]
    assert diagnostics["calibration_writes_applied"] == 1 and diagnostics["secret"].endswith(
        "uds-secret")
    told = [(e["kind"], e["subject"]) for e in ecu_sum["events"]
            if e["kind"] in ("dtc_set", "dtc_cleared")]
    assert ("dtc_set", "U10B1-83") in told and ("dtc_cleared", "fault memory") in told
    print(f"tester asked again {ask.repeats} times; ECU answers {diagnostics['answers']}; "
          f"max jerk {metrics['max_jerk']:.3f} m/s^3, slip {metrics['slip_start_s']:.3f}-"
          f"{metrics['slip_end_s']:.3f} s; ECU response p99 "
          f"{ecu_sum['timing']['lateness_p99_us']:.0f} us, overruns "
          f"{ecu_sum['timing']['overruns']}")


def rate(log: Path, frame_id: int, start: float, end: float) -> float:
    """Frames of `frame_id` a node received in [start, end) (unix s) over the DBC rate."""
    n = sum(1 for m in read_log(log) if m.is_rx and m.arbitration_id == frame_id
            and start <= m.timestamp < end)
    return n * CYCLE_S / (end - start)


@pytest.mark.slow
def test_the_cyclic_frames_keep_their_rates_while_a_tester_reads_at_50_requests_per_s(
        tmp_path: Path) -> None:
    port = free_udp_port()
    ecu, plant = nodes(tmp_path, port, "8")
    try:
        ecu.wait_for("UDS diagnostics on", START_S)
        first = plant.wait_for("plant: t=2 s", START_S)
        assert first
        pace = threading.Event()  # never set: its wait is the tester's clock
        unanswered = 0
        with uds_client(port) as client:
            start = time.time()
            begun = time.monotonic()
            for i in range(LOAD_REQUESTS):
                try:
                    assert read(client, ECU_TIME) > 0
                except TimeoutException:
                    unanswered += 1  # told below, with the ECU's figures
                pace.wait(max(0.0, begun + (i + 1) / REQUESTS_PER_S - time.monotonic()))
            end = time.time()
        finish(plant, ecu)
    finally:
        ecu.kill()
        plant.kill()
    achieved = LOAD_REQUESTS / (end - start)
    assert achieved > 0.5 * REQUESTS_PER_S, f"the tester made only {achieved:.0f} requests/s"
    ecu_sum = read_json(tmp_path / "ecu.json")
    assert unanswered == 0, (unanswered, ecu_sum["diagnostics"], ecu_sum["timing"])
    assert ecu_sum["diagnostics"]["answers"]["positive"] >= LOAD_REQUESTS
    t0 = min(m.timestamp for m in read_log(tmp_path / "ecu.log") if m.is_rx
             and m.arbitration_id == PLANT_SPEEDS)  # the plant's first step, as the ECU saw it
    figures = [f"tester {achieved:.1f} requests/s for {end - start:.2f} s"]
    for log, frame_id in ((tmp_path / "plant.log", ECU_COMMAND),
                          (tmp_path / "ecu.log", PLANT_SPEEDS)):
        quiet = (rate(log, frame_id, t0 + 1, start) + rate(log, frame_id, end, t0 + 7.5)) / 2
        during = rate(log, frame_id, start, end)
        figures.append(f"{log.stem} receives {NAMES[frame_id]} at {quiet:.1%} of "
                       f"the DBC rate without, {during:.1%} with the tester")
        assert quiet > 0.5, f"{log.name}: only {quiet:.0%} of the DBC rate without a tester"
        assert 0.8 <= during / quiet <= 1.2, (log.name, quiet, during, achieved)
    timing = ecu_sum["timing"]
    figures.append(f"ECU response p50 {timing['lateness_p50_us']:.0f} us, p99 "
                   f"{timing['lateness_p99_us']:.0f} us, overruns {timing['overruns']}")
    print("; ".join(figures))  # the README's figures (pytest -s)
