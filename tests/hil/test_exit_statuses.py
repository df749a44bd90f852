"""The exit statuses, on real processes (hevhil.harness.supervisor): SIGTERM 143 and SIGINT 130
with the summary printed and the log closed, 3 for a run that ended in a safe state; a
stopped real-time plant reports the wall time it ran."""

from __future__ import annotations

import json
import re
import signal
from pathlib import Path

import pytest

from hevhil.canio.bus import free_udp_port
from hevhil.canio.recording import read_log, sidecar_path
from hevhil.harness.supervisor import Child, module_argv
from hevhil.runtime.node_cli import EXIT_SAFE_STATE

ROOT = Path(__file__).resolve().parents[2]
START_S = 60  # a loaded machine starts two interpreters slowly


def bus(port: int) -> list[str]:
    return ["-i", "udp_multicast", "--bus-kwargs", f"port={port}"]


def hevhil_run(tmp_path: Path, *argv: str) -> Child:
    return Child("hevhil run", module_argv("hevhil.cli", "run", *bus(free_udp_port()),
                                           "--summary", str(tmp_path / "run.json"), *argv),
                 cwd=ROOT)


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stopped_run_exits_128_plus_the_signal_with_its_summary_and_its_log(
        tmp_path: Path, signum: int, status: int) -> None:
    log = tmp_path / "run.log"
    run = hevhil_run(tmp_path, "--clock", "lockstep", "--duration", "600", "--log", str(log))
    try:
        run.wait_for("plant: t=1 s", START_S)
        run.signal(signum)
        assert run.wait(30) == status
    finally:
        run.kill()
    name = signal.Signals(signum).name
    assert any(f"hevhil run: stopped by {name}, stopping both nodes" in line
               for line in run.lines)
    assert any(line.startswith("hevhil run: case III, lockstep clock") for line in run.lines)
    summary = json.loads((tmp_path / "run.json").read_text())
    assert summary["exit_status"] == status
    # the nodes were stopped by the runner's SIGTERM: each said so and wrote its summary
    stops = [e for e in summary["events"] if e["kind"] == "stopped"]
    assert {e["node"] for e in stops} == {"plant", "ecu"}
    assert summary["plant_timing"]["steps"] == summary["plant_steps"] > 1000
    ended = json.loads(sidecar_path(log).read_text())["ended"]
    assert ended["exit_status"] == 143 and ended["frames"] == sum(1 for _ in read_log(log))


def test_a_run_that_ends_in_the_safe_state_exits_3_and_its_log_says_so(tmp_path: Path) -> None:
    plan = tmp_path / "plan.yaml"
    plan.write_text("steps:\n  - {at: 1.0, for: 10.0, action: drop, message: ECU_Command}\n")
    log = tmp_path / "run.blf"
    run = hevhil_run(tmp_path, "--clock", "realtime", "--duration", "2", "--faults", str(plan),
                     "--log", str(log))
    try:
        assert run.wait(START_S + 60) == EXIT_SAFE_STATE, run.lines[-8:]
    finally:
        run.kill()
    assert any(line.startswith("plant: t=2.000 s (") and
               line.endswith(" run ended in the safe state: exit status 3") for line in run.lines)
    assert any("plant safety: ENDED IN ITS SAFE STATE" in line for line in run.lines)
    summary = json.loads((tmp_path / "run.json").read_text())
    # the plant, whose commands were dropped (the ECU's own end is the host's timing)
    assert summary["ended_in_safe_state"]["plant"] is True
    ended = json.loads(sidecar_path(log).read_text())["ended"]
    assert ended["ended_in_safe_state"] is True and ended["exit_status"] == EXIT_SAFE_STATE


def test_a_realtime_plant_stopped_by_sigterm_reports_the_wall_time_it_ran(
        tmp_path: Path) -> None:
    port = free_udp_port()
    node = ["--clock", "realtime", "--duration", "60"]
    ecu = Child("ecu", module_argv("ecu_node", *bus(port), *node), cwd=ROOT)
    plant = Child("plant", module_argv("plant_node", *bus(port), *node, "--summary",
                                       str(tmp_path / "plant.json")), cwd=ROOT)
    try:
        plant.wait_for("plant: t=2 s", START_S)
        plant.signal(signal.SIGTERM)
        assert plant.wait(30) == 143
    finally:
        plant.kill()
        ecu.kill()
    summary = json.loads((tmp_path / "plant.json").read_text())
    # paced: the plant never runs ahead of the wall clock, so the wall time is at least the
    # simulated time (before this was kept, a stopped plant said "0.00 s")
    assert summary["wall_s"] >= summary["simulated_s"] >= 2.0
    assert summary["timing"]["steps"] == summary["plant_steps"]
    assert summary["timing"]["lateness_p99_us"] is not None
    line = next(line for line in plant.lines if " steps in " in line)
    steps, wall = re.match(r"plant: (\d+) steps in ([\d.]+) s;", line).groups()
    assert int(steps) == summary["plant_steps"] and float(wall) == round(summary["wall_s"], 2)
    assert plant.lines[-1] == "plant: stopped by SIGTERM (exit status 143)"
