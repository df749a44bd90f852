"""kill -9 and restart of a node mid-run on the realtime clock.

The plant keeps its own time: it must reach its safe state within 3 ECU_Command cycles of the
last valid frame (as its loop measured it, allowing its own measured lateness), resume when a
restarted ECU rejoins, and finish the run. A killed plant puts the ECU in its safe state; a
restarted plant is followed. The killed node's frame log stays readable.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest
from procs import ENDED, node, read

from hevhil.canio.bus import free_udp_port
from hevhil.canio.recording import read_log
from hevhil.harness.supervisor import Child
from hevhil.protocol.dbc import load_dbc

T_MS = load_dbc().cycle_ms["ECU_Command"]
PLANT_TICK_MS = 1.0
START_S = 60  # generous start-up bound on a loaded machine
RUN_S = "20"  # the first test's run, ECU killed at 3 s and restarted at 5 s
pytestmark = pytest.mark.slow


def kill_9(proc: Child) -> None:
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait(10) == -signal.SIGKILL


def stop_all(*procs: Child | None) -> None:
    for proc in procs:
        if proc is not None:
            proc.kill()


def test_ecu_killed_plant_goes_safe_in_3_cycles_and_a_rejoined_ecu_completes_the_run(
        tmp_path: Path) -> None:
    # 15 s of the run left after the ECU's restart: its start-up on a busy host takes seconds
    port = free_udp_port()
    plant = node("plant_node", port, tmp_path / "plant.json", "--duration", RUN_S)
    ecu = node("ecu_node", port, tmp_path / "ecu1.json", "--duration", RUN_S,
               "--log", str(tmp_path / "ecu1.log"))
    second = None
    try:
        plant.wait_for("plant: t=3 s", START_S)
        kill_9(ecu)
        plant.wait_for("plant: t=5 s", 30)  # the plant runs on without its ECU
        second = node("ecu_node", port, tmp_path / "ecu2.json", "--duration", RUN_S, "--rejoin")
        second.wait_for("step count synchronised from the heartbeat phase", 30)
        assert plant.wait(60) in ENDED, plant.lines[-5:]
        assert second.wait(30) in ENDED, second.lines[-5:]
    finally:
        stop_all(plant, ecu, second)
    summary = read(tmp_path / "plant.json")
    safety = summary["safety"]
    assert safety["safe_entries"] >= 1 and safety["resumed"] >= 1
    lateness_ms = summary["timing"]["lateness_max_us"] / 1000
    # Held for exactly the timeout on the plant's own clock; later only by its own lateness.
    assert 3 * T_MS <= safety["latencies_ms"][0] <= 3 * T_MS + PLANT_TICK_MS + lateness_ms
    assert summary["plant_steps"] == int(RUN_S) * 1000
    rejoined = read(tmp_path / "ecu2.json")
    assert rejoined["safety"]["clock_resyncs"] == 1
    assert rejoined["control_steps"] == int(RUN_S) * 500
    frames = list(read_log(tmp_path / "ecu1.log"))  # the killed ECU's log is readable
    command_id = load_dbc().message("ECU_Command").frame_id
    assert sum(f.arbitration_id == command_id for f in frames) > 500  # > 1 s of its commands


def test_plant_killed_ecu_goes_safe_and_follows_a_restarted_plant(tmp_path: Path) -> None:
    port = free_udp_port()
    ecu = node("ecu_node", port, tmp_path / "ecu.json", "--duration", "6", "--peer-timeout",
               "30")
    plant = node("plant_node", port, tmp_path / "plant1.json", "--duration", "6")
    second = None
    try:
        plant.wait_for("plant: t=2 s", START_S)
        kill_9(plant)
        second = node("plant_node", port, tmp_path / "plant2.json", "--duration", "6")
        assert second.wait(90) in ENDED, second.lines[-5:]
        assert ecu.wait(30) in ENDED, ecu.lines[-5:]
    finally:
        stop_all(ecu, plant, second)
    safety = read(tmp_path / "ecu.json")["safety"]
    assert safety["safe_entries"] >= 1 and safety["clock_resyncs"] == 1
    assert safety["usable"] is True
    restarted = read(tmp_path / "plant2.json")
    assert restarted["tracking"]["max_speed_error_kmh"] < 2.0  # it was controlled again
