"""`hevhil replay`: the recorded case III run played back into the same ECU matches it on every
signal; into an ECU with one changed gain it parts, at the step the slip starts; into the plant
it reproduces the recorded plant frames to the bit; at the recorded pace into an ECU that was
already running, the same."""

from __future__ import annotations

import json
import re
from pathlib import Path

import can
import pytest
from conftest import CHANGED_GAIN, NODE_TIMEOUT_S, Recording, bus_flags

from hevhil.canio.bus import free_udp_port
from hevhil.canio.recording import read_log
from hevhil.cli import main as hevhil_main
from hevhil.harness.supervisor import Child, module_argv
from hevhil.protocol.dbc import load_dbc

STEPS = 1500  # the recording's 3 s of 2 ms control steps
PNG = b"\x89PNG\r\n\x1a\n"


def replay(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    status = hevhil_main(["replay", *map(str, argv), *bus_flags(free_udp_port())])
    out = capsys.readouterr()
    return status, out.out, out.err


def payloads(frames: list[can.Message], node: str) -> dict[str, list[bytes]]:
    """`node`'s payloads per message, from its first frame of a control step on."""
    dbc = load_dbc()
    names = {m.frame_id: m.name for m in dbc.sent_by(node)}
    found: dict[str, list[bytes]] = {name: [] for name in names.values()}
    started = False
    for msg in frames:
        name = names.get(msg.arbitration_id)
        started = started or name in ("PLANT_Torques", "ECU_Command")
        if name and started:
            found[name].append(bytes(msg.data))
    return found


def test_the_recording_replayed_into_the_same_ecu_matches_on_every_signal(
        recording: Recording, capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = replay(capsys, recording.mf4, "--into", "ecu", "--json")
    assert status == 0, err[-3000:]
    result = json.loads(out)
    assert result["passed"] and result["first_step"] is None
    assert result["steps"] == STEPS and result["case"] == "III"
    assert result["config"] == str(recording.config)  # the recording's, from its sidecar
    assert result["frames"]["ECU_Command"] == {"recorded": STEPS, "replayed": STEPS}
    for signal in result["signals"]:
        if signal["judged"]:
            assert signal["max_diff"] <= signal["tolerance"], signal
            assert signal["compared"] > 0


def test_an_ecu_with_one_changed_gain_parts_where_the_slip_starts(
        recording: Recording, changed_config: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    figure = tmp_path / "differ.png"
    status, out, err = replay(capsys, recording.log, "--into", "ecu", "--config", changed_config,
                              "--figure", figure)
    assert status == 1, err[-3000:]
    verdict = out.strip().splitlines()[-1]
    found = re.fullmatch(r"FAIL: \d+ signals? beyond 1 DBC step; the replay parts from the "
                         r"recording at step (\d+) \(t = ([\d.]+) s\): "
                         r"ECU_Command\.MotorTorqueReq.*", verdict)
    assert found, (verdict, CHANGED_GAIN)
    parts = int(found.group(1))
    dbc = load_dbc()
    period_s = dbc.control_period_ns / 1e9
    assert found.group(2) == f"{parts * period_s:.3f}"
    # The gain acts only while the clutch slips, through chi theta(S), and the surface S starts
    # the slip at zero (M0 = k (x(0) - x_d(0)), Eq. 12): the replay parts inside the slip,
    # after its first step, and never before it.
    modes = dbc.layout("ECU_Command").signal("DriveMode")
    commands = payloads(list(read_log(recording.log)), "ECU")["ECU_Command"]
    slip = dbc.code("DriveMode", "CLUTCH_SLIP")
    first_slip = next(k for k, data in enumerate(commands) if modes.raw(data) == slip)
    assert first_slip < parts and all(modes.raw(c) == slip for c in commands[first_slip:parts + 1])
    rows = {line.split()[0]: line for line in out.splitlines() if line.startswith("  ECU_")}
    assert rows["ECU_Command.MotorTorqueReq"].rstrip().endswith(
        f"{parts} (t = {parts * period_s:.3f} s)")
    assert rows["ECU_Command.EngineTorqueReq"].rstrip().endswith(" -")  # the engine's law as was
    assert figure.read_bytes()[:8] == PNG


def test_the_recording_replayed_into_the_plant_reproduces_its_frames(
        recording: Recording, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    session = tmp_path / "replay.log"
    status, out, err = replay(capsys, recording.mf4, "--into", "plant", "--log", session)
    assert status == 0, err[-3000:]
    assert out.strip().splitlines()[-1].startswith("PASS: all ")
    recorded = payloads(list(read_log(recording.mf4)), "PLANT")
    replayed = payloads(list(read_log(session)), "PLANT")
    assert replayed == recorded  # every plant frame, CRC and counters included, to the bit
    assert len(replayed["PLANT_Speeds"]) == STEPS


def test_at_the_recorded_pace_into_an_ecu_already_running(
        recording: Recording, capsys: pytest.CaptureFixture[str]) -> None:
    bus = bus_flags(free_udp_port())
    ecu = Child("ecu", module_argv("ecu_node", *bus, "--clock", "lockstep", "--config",
                                   str(recording.config)))
    try:
        status = hevhil_main(["replay", str(recording.mf4), "--into", "ecu", "--external",
                              "--speed", "1", "--json", *bus])
        out = capsys.readouterr()
        assert status == 0, out.err[-3000:]
        assert ecu.wait(NODE_TIMEOUT_S) == 0, ecu.tail()
    finally:
        ecu.stop()
    result = json.loads(out.out)
    assert result["passed"] and result["speed"] == "1" and result["external"]


def test_an_ecu_that_cannot_start_fails_the_replay_at_once(
        recording: Recording, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    broken = tmp_path / "broken"
    broken.mkdir()
    for name in ("vehicle.yaml", "scenario.yaml"):
        (broken / name).write_text((recording.config / name).read_text())
    (broken / "controllers.yaml").write_text("surface: [not, a, mapping]\n")
    status, _out, err = replay(capsys, recording.mf4, "--into", "ecu", "--config", broken,
                               "--peer-timeout", "60")
    assert status == 1
    assert "the ECU stopped after 0 steps" in err  # seen when it ended, not after 60 s


def test_the_first_seconds_of_a_recording_replay_alone(
        recording: Recording, capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = replay(capsys, recording.mf4, "--into", "plant", "--duration", "1",
                              "--json")
    assert status == 0, err[-3000:]
    result = json.loads(out)
    assert result["passed"] and result["steps"] == STEPS // 3
    assert result["frames"]["PLANT_Speeds"] == {"recorded": STEPS // 3, "replayed": STEPS // 3}
    assert result["frames"]["PLANT_Status"] == {"recorded": 10, "replayed": 10}
