"""UDS on a real vcan0 (run inside .ci/vcan-vm): both nodes as processes in a lockstep case III
run, and a tester that is not hevhil's: udsoncan's client over can-isotp on a python-can
socketcan bus opened here.

The DID codecs are transcribed from the README's DID table, the key is computed with hmac from
the secret file the ECU was given, the bad-CRC frame is put on vcan0 by this test's own bus:
nothing of hevhil's tester (`hevhil diag`) is used. Lockstep, as in test_nodes_on_vcan: the VM
is emulated (TCG, some 50 steps/s), so nothing here asserts timing; the run is long enough in
scenario time for every exchange (13 s: case III's clutch slip, which refuses writes, begins at
13.6 s) and is stopped with SIGTERM once the tester is done.
"""

from __future__ import annotations

import importlib.metadata
import json
import signal
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, TypeVar

import can
import pytest
import udsoncan
from canutils import VCAN_CHANNEL, open_bus, requires_vcan
from support.uds_tester import open_tester
from udsoncan.client import Client
from udsoncan.exceptions import NegativeResponseException, TimeoutException

from ecu_node.__main__ import main as ecu_main
from hevhil.harness.runner import forwarded
from hevhil.harness.supervisor import Child
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.fault_plan import corrupt
from plant_node.__main__ import main as plant_main

pytestmark = [pytest.mark.vcan, requires_vcan, pytest.mark.timeout(900)]

DBC = load_dbc()
SECRET = b"the vcan bench's own secret"
WAIT_S = 300.0  # bound on a node's start-up and end in the guest (a fork, no fresh import)
ANSWER_S = 30.0  # udsoncan's bound on each answer: the guest is emulated and loaded
ISOTP_WAIT_MS = 10_000  # the tester's ISO-TP bounds on a flow control / consecutive frame
ASKS = 3  # a tester asks again when an answer does not come (a stalled guest)
DTC_SEEN_S = 120.0  # the bad frame to a listed DTC: monitors every 100 ms of control time
SCENARIO_S = 13.0  # lockstep scenario seconds: the run is stopped long before, see above
SPEEDS = DBC.message("PLANT_Speeds").frame_id
COMMAND = DBC.message("ECU_Command").frame_id
CRC_DTC = 0xD0B183  # U10B1-83, PLANT_Speeds: E2E CRC wrong (README, DTC table)
FAILED = 0x2D  # testFailed, pendingDTC, confirmedDTC, testFailedSinceLastClear
VERSION, SESSION, DBC_HASH, CASE, SIGMA = 0xF195, 0xF186, 0xFD00, 0xFD01, 0xFD22
# The README's DID table, for udsoncan (raw integers: smc.sigma is uint32 x 0.001).
CODECS: dict[int, Any] = {
    VERSION: udsoncan.AsciiCodec(20), SESSION: udsoncan.DidCodec(">B"),
    DBC_HASH: udsoncan.DidCodec(">I"), CASE: udsoncan.DidCodec(">B"),
    SIGMA: udsoncan.DidCodec(">I"),
}
T = TypeVar("T")


def uds_client() -> AbstractContextManager[Client]:
    """The tester on a socketcan bus of its own (the kernel filters it to the answers)."""
    bus = open_bus(VCAN_CHANNEL, can_filters=[{"can_id": 0x7E8, "can_mask": 0x7FF,
                                               "extended": False}])
    return open_tester(bus, CODECS, SECRET, ANSWER_S,
                  {"rx_flowcontrol_timeout": ISOTP_WAIT_MS,
                   "rx_consecutive_frame_timeout": ISOTP_WAIT_MS},
                  p2_star_timeout=ANSWER_S)


def ask(request: Callable[[], T]) -> T:
    """The request's answer, asked again up to ASKS times when none comes (as testers do)."""
    for attempt in range(ASKS):
        try:
            return request()
        except TimeoutException:
            if attempt == ASKS - 1:
                raise
    raise AssertionError("unreachable")


def plain(value: Any) -> Any:
    """udsoncan's DidCodec decodes to a tuple of struct fields: one field, one value."""
    return value[0] if isinstance(value, tuple) and len(value) == 1 else value


def failed_dtcs(client: Client) -> set[int]:
    return {dtc.id for dtc in client.get_dtc_by_status_mask(FAILED).service_data.dtcs}


def wait_for_frame(bus: can.BusABC, frame_id: int, timeout_s: float) -> can.Message:
    """The next frame `frame_id` on `bus` (bounded: AssertionError after `timeout_s`)."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        msg = bus.recv(left)
        if msg is not None and msg.arbitration_id == frame_id and not msg.is_extended_id:
            return msg
    raise AssertionError(f"no frame 0x{frame_id:03X} on {VCAN_CHANNEL} within {timeout_s:g} s")


def start_nodes(folder: Path) -> dict[str, Child]:
    """The ECU (given the secret file) then the plant, lockstep case III on vcan0, forked from
    this process with the argv `hevhil run` gives them."""
    secret = folder / "uds-secret"
    secret.write_bytes(SECRET + b"\n")
    shared = forwarded(["--interface", "socketcan", "--channel", VCAN_CHANNEL, "--clock",
                        "lockstep", "--case", "III", "--duration", f"{SCENARIO_S:g}",
                        "--peer-timeout", f"{WAIT_S:g}"], None)
    ecu = Child("ecu_node", target=ecu_main, args=([
        *shared, "--uds-secret-file", str(secret), "--summary", str(folder / "ecu.json")],))
    plant = Child("plant_node", target=plant_main,
                  args=([*shared, "--summary", str(folder / "plant.json")],))
    return {"ecu_node": ecu, "plant_node": plant}


def test_udsoncan_reads_dids_and_dtcs_and_calibrates_an_ecu_on_vcan0(tmp_path: Path) -> None:
    watch = open_bus(VCAN_CHANNEL, can_filters=[
        {"can_id": frame_id, "can_mask": 0x7FF, "extended": False}
        for frame_id in (SPEEDS, COMMAND)])
    procs: dict[str, Child] = {}
    try:
        procs = start_nodes(tmp_path)
        ecu = procs["ecu_node"]
        ecu.wait_for("UDS diagnostics on", WAIT_S)
        # The run under way: the ECU answered a step (its live values exist from then on).
        wait_for_frame(watch, COMMAND, WAIT_S)
        speeds = wait_for_frame(watch, SPEEDS, WAIT_S)
        with uds_client() as client:
            # Identification and live values, several DIDs in one request (multi-frame answer).
            answer = ask(lambda: client.read_data_by_identifier([VERSION, SESSION, DBC_HASH,
                                                                 CASE]))
            values = {did: plain(v) for did, v in answer.service_data.values.items()}
            assert values[VERSION].rstrip() == importlib.metadata.version("hevhil")
            assert values[SESSION] == 1 and values[DBC_HASH] == DBC.hash32
            assert values[CASE] == DBC.case_code("III")

            # Fault memory: a PLANT_Speeds with a bad CRC on vcan0 sets U10B1-83; a clear.
            assert CRC_DTC not in ask(lambda: failed_dtcs(client))
            watch.send(corrupt(speeds, "crc", DBC))  # a copy of the plant's, CRC byte inverted
            deadline = time.monotonic() + DTC_SEEN_S
            listed: set[int] = set()
            while CRC_DTC not in listed and time.monotonic() < deadline:
                listed = ask(lambda: failed_dtcs(client))  # each answer bounded by ANSWER_S
            assert CRC_DTC in listed, f"U10B1-83 not listed within {DTC_SEEN_S:g} s"
            assert ask(lambda: client.clear_dtc(0xFFFFFF)).positive
            assert CRC_DTC not in ask(lambda: failed_dtcs(client))

            # Guarded calibration: refused without security access, then unlocked and written.
            sigma = plain(ask(lambda: client.read_data_by_identifier_first(SIGMA)))
            assert ask(lambda: client.change_session(3)).positive
            with pytest.raises(NegativeResponseException) as refused:
                ask(lambda: client.write_data_by_identifier(SIGMA, sigma + 1))
            assert refused.value.response.code == 0x33  # securityAccessDenied
            assert ask(lambda: client.unlock_security_access(1)).positive
            assert ask(lambda: client.write_data_by_identifier(SIGMA, sigma + 1)).positive
            # Applied at the ECU's next step, before the step that serves this read.
            assert plain(ask(lambda: client.read_data_by_identifier_first(SIGMA))) == sigma + 1
            assert plain(ask(lambda: client.read_data_by_identifier_first(SESSION))) == 3
        for proc in procs.values():  # SIGTERM: each stops at a step and writes its summary
            proc.signal(signal.SIGTERM)
        exit_codes = {node: proc.wait(WAIT_S) for node, proc in procs.items()}
    finally:
        for proc in procs.values():
            proc.stop()
        watch.shutdown()
    outputs = {node: proc.tail(20) for node, proc in procs.items()}
    stopped = 128 + signal.SIGTERM
    assert exit_codes == {"ecu_node": stopped, "plant_node": stopped}, outputs
    assert "ecu: bus socketcan vcan0" in procs["ecu_node"].lines, outputs["ecu_node"]
    summary = json.loads((tmp_path / "ecu.json").read_text())
    assert summary["error"] == "SIGTERM"  # the stop this test asked for, and no other
    diagnostics = summary["diagnostics"]
    # (one write; more only if the tester had to ask again: the same value, harmless)
    assert 1 <= diagnostics["calibration_writes_applied"] <= ASKS, diagnostics
    assert diagnostics["secret"].endswith("uds-secret"), diagnostics
    assert summary["bus"]["messages"]["PLANT_Speeds"]["crc"] == 1, summary["bus"]
    told = [(e["kind"], e["subject"]) for e in summary["events"]
            if e["kind"] in ("dtc_set", "dtc_cleared")]
    # The bad CRC's DTC set once, then the memory cleared (under TCG the ECU's loop also
    # misses deadlines, and the overrun DTC may be set beside it)
    ours = [event for event in told if event[1] in ("U10B1-83", "fault memory")]
    assert ours == [("dtc_set", "U10B1-83"), ("dtc_cleared", "fault memory")], told
