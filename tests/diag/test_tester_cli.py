"""`hevhil diag`, the tester, against a running UDS server endpoint on a private udp_multicast
port: decoded answers as text and JSON, refusals and bad input as one line."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from uds_bench import SECRET, Bench, live_values

from ecu_node.diag.transport import Serving, serve
from hevhil.canio.bus import free_udp_port, open_bus
from hevhil.cli import main
from hevhil.protocol.uds.catalog import SERVER_RECEIVE_IDS
from hevhil.protocol.uds.security import ENVIRONMENT


@dataclass
class Ecu:
    bench: Bench
    endpoint: Serving
    port: int

    def diag(self, *argv: str) -> int:
        """`hevhil diag ARGV... BUS FLAGS` (the bus flags after the action)."""
        return main(["diag", *argv, "-i", "udp_multicast", "--bus-kwargs", f"port={self.port}"])


@pytest.fixture
def ecu(bench: Bench, monkeypatch: pytest.MonkeyPatch) -> Iterator[Ecu]:
    monkeypatch.setenv(ENVIRONMENT, SECRET.decode())
    port = free_udp_port()
    bus, _ = open_bus(argparse.Namespace(interface="udp_multicast", channel=None,
                                         bus_kwargs={"port": port}), SERVER_RECEIVE_IDS)
    endpoint = serve(bus, bench.server, on_reset=bench.on_reset)
    bench.live.publish(live_values())
    yield Ecu(bench, endpoint, port)
    endpoint.stop()
    bus.shutdown()


def _out(capsys: pytest.CaptureFixture[str]) -> tuple[list[str], list[str]]:
    captured = capsys.readouterr()
    err = [line for line in captured.err.splitlines() if not line.startswith("hevhil diag: udp")]
    return captured.out.splitlines(), err


def test_read_prints_decoded_values(ecu: Ecu, capsys) -> None:
    assert ecu.diag("read", "F195", "mode", "0xFD03", "vehicle_speed") == 0
    out, err = _out(capsys)
    assert out[1:] == ["FD02 mode: 3 (CLUTCH_SLIP)", "FD03 sliding_surface: -1.250 rad/s",
                       "FD11 vehicle_speed: 20.25 km/h"]
    assert out[0].startswith("F195 software_version: ") and err == []


def test_read_as_json_with_the_flags_before_the_action(ecu: Ecu, capsys) -> None:
    assert main(["diag", "-i", "udp_multicast", "--bus-kwargs", f"port={ecu.port}", "--json",
                 "read", "case", "overruns"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["did"], r["value"], r["text"]) for r in rows] == [
        ("FD01", 2, "2 (III)"), ("FD07", 2, "2")]


def test_write_unlocks_and_queues_the_value(ecu: Ecu, capsys) -> None:
    assert ecu.diag("write", "smc.chi", "120.5") == 0
    assert capsys.readouterr().out.strip() == (
        "FD21 smc.chi <- 120.500 Nm: accepted, in effect from the ECU's next control step")
    assert ecu.bench.calibration.apply_pending() == {"smc.chi": 120.5}


def test_a_write_with_the_wrong_secret_is_refused_in_one_line(
        ecu: Ecu, capsys, tmp_path: Path) -> None:
    (tmp_path / "secret").write_text("not the ECU's\n")
    assert ecu.diag("--uds-secret-file", str(tmp_path / "secret"), "write", "smc.k", "3") == 1
    out, err = _out(capsys)
    assert out == [] and err == ["hevhil diag: write: the ECU refused: InvalidKey (0x35)"]


def test_a_value_out_of_range_is_refused_by_the_ecu(ecu: Ecu, capsys) -> None:
    assert ecu.diag("write", "smc.chi", "2500") == 1
    assert _out(capsys)[1] == ["hevhil diag: write: the ECU refused: RequestOutOfRange (0x31)"]
    assert ecu.bench.calibration.apply_pending() == {}


def test_read_dtc_shows_status_occurrences_and_snapshots(ecu: Ecu, capsys) -> None:
    assert ecu.diag("read-dtc") == 0
    assert capsys.readouterr().out.strip() == "no DTC with a status bit in 0x2D"
    bench = ecu.bench
    bench.memory.report(bench.code("PLANT_Speeds.timeout"), True, bench.context())
    assert ecu.diag("read-dtc") == 0
    out, _ = _out(capsys)
    assert out == [
        "U10B1-87 PLANT_Speeds.timeout: PLANT_Speeds: no valid frame for 3 cycle times",
        "  status 0x2F testFailed testFailedThisOperationCycle pendingDTC confirmedDTC "
        "testFailedSinceLastClear; occurrences 1",
        "  first: ecu_time 12.340 s, mode 3 (CLUTCH_SLIP), vehicle_speed 19.50 km/h, "
        "message PLANT_Speeds (0x0B1)",
        "  latest: ecu_time 12.340 s, mode 3 (CLUTCH_SLIP), vehicle_speed 19.50 km/h, "
        "message PLANT_Speeds (0x0B1)"]
    assert ecu.diag("--json", "read-dtc") == 0
    [row] = json.loads(capsys.readouterr().out)
    assert (row["dtc"], row["status"], row["snapshots"]["first"]["message_id"]) == (
        "U10B1-87", 0x2F, 0x0B1)


def test_clear_dtc_session_and_reset(ecu: Ecu, capsys) -> None:
    bench = ecu.bench
    bench.memory.report(bench.code("safe_state"), True, bench.context())
    assert ecu.diag("clear-dtc") == 0
    assert bench.memory.matching(0x2D) == []
    assert ecu.diag("session", "extended") == 0
    assert ecu.diag("reset", "--soft") == 0
    out, _ = _out(capsys)
    assert out == ["fault memory cleared", "session extended P2 50 ms P2* 5000 ms",
                   "ECU reset (soft) accepted: the ECU logic restarts"]
    assert bench.wait_resets(1) == [3]


@pytest.mark.parametrize("argv, message", [
    (("read", "speed"), "unknown DID 'speed'"),
    (("write", "F195", "1"), "DID F195 software_version is not writable"),
    (("write", "smc.chi", "-1"), "FD21 smc.chi: -1.0 does not fit its coding"),
])
def test_bad_input_is_one_line_before_the_bus_opens(capsys, argv, message) -> None:
    assert main(["diag", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and message in captured.err


def test_no_ecu_is_one_line(capsys) -> None:
    port = str(free_udp_port())
    assert main(["diag", "-i", "udp_multicast", "--bus-kwargs", f"port={port}", "--timeout",
                 "0.3", "read", "F195"]) == 1
    _, err = _out(capsys)
    assert len(err) == 1 and "TimeoutException" in err[0]
    assert "no answer from the ECU on udp_multicast 239.74.163.2" in err[0]
    assert f"port={port}" in err[0]
    assert "hevhil run" in err[0]


def test_a_missing_dependency_names_the_extra(capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "udsoncan", None)
    assert main(["diag", "read", "F195"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'hevhil[diag]'" in err
