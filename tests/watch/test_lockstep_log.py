"""A lockstep HIL run recorded to a candump `.log` gives back the run's own metrics.

`hevhil run --clock lockstep --log` records a run on a private udp_multicast port through the
plant node (loss-free: the plant logs what it sends and every command it receives). Case I,
whose jerk stands well above the floor that VehicleAccel's 0.02 m/s^2 resolution puts under a
jerk computed from frames.
The log is read twice, independently: by python-can (`hevhil.canio.recording.read_log`, our E2E
checks and DBC decode) and by `python -m cantools decode` (its own parser and decoder). Both
must give identical metrics, and match what the plant computed live from its 1 ms trace
within what the DBC's resolution and the 2 ms frame grid allow.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from hevhil.analysis.logtrace import trace_from_decoded, trace_from_frames
from hevhil.canio.bus import free_udp_port
from hevhil.canio.recording import read_log
from hevhil.config import load_config
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime import metrics

DURATION_S = 17.5  # the slip (about 13.4-14.5 s in case I) and the 2 s after lock
CASE = "I"
KEYS = ("friction_loss_kj", "max_jerk", "max_velocity_error_pct", "slip_start_s", "slip_end_s")
_DECODED = re.compile(r" :: (\w+)\((.*)\)$")

pytestmark = pytest.mark.slow


def cli(*argv: str) -> list[str]:
    return [sys.executable, "-m", "hevhil.cli", *argv]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    """(live metrics of the run, its log), recorded by the plant through `hevhil run --log`."""
    log, port = tmp_path_factory.mktemp("lockstep") / "run.log", free_udp_port()
    bus = ["-i", "udp_multicast", "--bus-kwargs", f"port={port}"]
    run = subprocess.run(cli("run", *bus, "--clock", "lockstep", "--case", CASE,
                             "--duration", str(DURATION_S), "--log", str(log), "--json"),
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout), log


def cantools_decoded(log: Path) -> Iterator[tuple[str, dict]]:
    """`python -m cantools decode --single-line --no-decode-choices DBC < log`, parsed."""
    with log.open() as stdin:
        out = subprocess.run([sys.executable, "-m", "cantools", "decode", "-s", "-c",
                              str(load_dbc().path)], stdin=stdin, capture_output=True,
                             text=True, check=True, timeout=300).stdout
    for line in out.splitlines():
        match = _DECODED.search(line)
        if match:
            values = {}
            for item in match.group(2).split(", "):
                name, value = item.split(": ")
                values[name] = float(value.split(" ")[0])
            yield match.group(1), values


def test_log_read_by_python_can_and_by_cantools_decode_gives_the_live_metrics(
        recorded: tuple[dict, Path]) -> None:
    live, log = recorded
    cycle, dbc = load_config().scenario.drive_cycle, load_dbc()
    by_python_can = trace_from_frames(read_log(log), dbc, cycle)
    by_cantools = trace_from_decoded(cantools_decoded(log), cycle, dbc)
    assert by_python_can.case == by_cantools.case == CASE
    assert by_python_can.rows_filled == by_cantools.rows_filled == 0  # the plant's log is whole
    assert not by_python_can.skipped
    ours, theirs = metrics.compute(by_python_can.trace), metrics.compute(by_cantools.trace)
    assert {k: ours[k] for k in KEYS} == pytest.approx({k: theirs[k] for k in KEYS}, abs=1e-9)

    # against the live run: the log holds DBC-quantised values every 2 ms, the plant's trace
    # exact ones every 1 ms. Slip instants agree to one control step; the velocity error to the
    # VehicleSpeed resolution (0.05 km/h) relative to the target speed there (~20 km/h).
    speed_lsb_kmh = dbc.layout("PLANT_Speeds").signal("VehicleSpeed").scale
    assert ours["slip_start_s"] == pytest.approx(live["slip_start_s"], abs=0.002)
    assert ours["slip_end_s"] == pytest.approx(live["slip_end_s"], abs=0.002)
    assert ours["friction_loss_kj"] == pytest.approx(live["friction_loss_kj"], rel=0.01)
    # jerk from 2 ms frames: VehicleAccel's 0.02 m/s^2 steps, differentiated after the 10 Hz
    # filter, add up to ~0.2 m/s^3 (seen: 0.16 on a 0.28 m/s^3 case III run)
    assert ours["max_jerk"] == pytest.approx(live["max_jerk"], rel=0.03, abs=0.2)
    assert ours["max_velocity_error_pct"] == pytest.approx(
        live["max_velocity_error_pct"], abs=100 * speed_lsb_kmh / 18.0)


def test_report_from_the_log_has_the_runs_metrics_and_figures(
        recorded: tuple[dict, Path], tmp_path: Path) -> None:
    live, log = recorded
    done = subprocess.run(cli("report", "--from-log", str(log), "--out", str(tmp_path)),
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    table = json.loads((tmp_path / "table5.json").read_text())
    assert list(table["cases"]) == [CASE]
    entry = table["cases"][CASE]
    assert entry["source"].startswith("run.log")
    assert entry["hevhil"]["friction_loss_kj"] == pytest.approx(live["friction_loss_kj"],
                                                                rel=0.01)
    for name in (f"case_{CASE}.png", "jerk_all_cases.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| I | no coordination" in (tmp_path / "table5.md").read_text()
