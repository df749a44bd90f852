"""The comparison of recorded and replayed answers on frames made with the nodes' own encoder:
the one-DBC-step rule, the first step where they part, missing frames, the timing signals;
and what a replay passes on to the node it starts."""

from __future__ import annotations

from pathlib import Path

import pytest

from hevhil.analysis.compare import TIMING_SIGNALS, answers, compare, render
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.tools.replay import node_tokens

DBC = load_dbc()
COMMAND = {"EngineTorqueReq": 100.0, "MotorTorqueReq": 50.0, "ClutchForceReq": 4000.0,
           "StarterReq": 0, "IgnitionReq": 1, "DriveMode": 3}
STATUS = {"Case": 2, "PlantDataInvalid": 0, "DbcMismatch": 0, "SlidingVariable": 0.0,
          "EngineSpeedTarget": 0.0, "Overruns": 0}
STEPS = 120


def ecu_frames(motor: dict[int, float] | None = None, overruns: int = 0,
               steps: int = STEPS) -> dict[str, list[bytes]]:
    """The ECU's payloads of `steps` control steps; `motor` changes MotorTorqueReq from a step."""
    encoders = {name: Encoder(DBC, name) for name in ("ECU_Command", "ECU_Status")}
    found: dict[str, list[bytes]] = {"ECU_Command": [], "ECU_Status": [], "ECU_Heartbeat": []}
    value = COMMAND["MotorTorqueReq"]
    for k in range(steps):
        value = (motor or {}).get(k, value)
        command = encoders["ECU_Command"].encode({**COMMAND, "MotorTorqueReq": value}, k)
        found["ECU_Command"].append(bytes(command.data))
        if k % DBC.control_steps("ECU_Status") == 0:
            status = encoders["ECU_Status"].encode({**STATUS, "Overruns": overruns})
            found["ECU_Status"].append(bytes(status.data))
    return found


def test_the_same_frames_pass_with_nothing_beyond_the_tolerance() -> None:
    result = compare(ecu_frames(), ecu_frames(), DBC, "ECU")
    assert result.passed and result.first_step is None
    assert all(s.max_diff == 0 and s.rms_diff == 0 for s in result.signals)
    judged = [n for m in DBC.sent_by("ECU") for n in DBC.app_signals(m.name)
              if n not in TIMING_SIGNALS]
    assert render(result).splitlines()[-1] == \
        f"PASS: all {len(judged)} judged signals within 1 DBC step"


def test_one_dbc_step_passes_and_two_fail_at_the_step_they_start() -> None:
    scale = DBC.layout("ECU_Command").signal("MotorTorqueReq").scale
    one = compare(ecu_frames(), ecu_frames({40: 50.0 + scale}), DBC, "ECU")
    assert one.passed
    two = compare(ecu_frames(), ecu_frames({40: 50.0 + 2 * scale}), DBC, "ECU")
    (differs,) = two.differing
    assert differs.name == "ECU_Command.MotorTorqueReq" and differs.first_step == 40
    assert differs.max_diff == pytest.approx(2 * scale)
    assert differs.rms_diff == pytest.approx(2 * scale * ((STEPS - 40) / STEPS) ** 0.5)
    assert two.first_step == 40
    assert "parts from the recording at step 40 (t = 0.080 s)" in render(two)
    wider = compare(ecu_frames(), ecu_frames({40: 50.0 + 2 * scale}), DBC, "ECU",
                    tolerance_steps=2)
    assert wider.passed


def test_a_replay_that_stops_early_parts_at_its_first_missing_frame() -> None:
    result = compare(ecu_frames(), ecu_frames(steps=70), DBC, "ECU")
    assert not result.passed and result.first_step == 70
    assert result.frames["ECU_Command"] == (STEPS, 70)
    assert result.missing_from == {"ECU_Command": 70, "ECU_Status": 100}


def test_the_loops_timing_is_reported_and_not_judged() -> None:
    result = compare(ecu_frames(), ecu_frames(overruns=3), DBC, "ECU")
    assert result.passed
    (overruns,) = [s for s in result.signals if s.signal in TIMING_SIGNALS]
    assert overruns.max_diff == 3 and not overruns.judged
    assert "(a loop's timing: not judged)" in render(result)


def test_answers_start_at_the_nodes_first_control_step() -> None:
    """A lockstep ECU's heartbeats before step 0 (as many as the wall clock allowed) are not
    answers: the frames count from its first ECU_Command."""
    heartbeat = Encoder(DBC, "ECU_Heartbeat").encode({"DbcHash": DBC.hash32,
                                                      "ProtocolVersion": 1})
    command = Encoder(DBC, "ECU_Command").encode(COMMAND, 0)
    found = answers([heartbeat, heartbeat, command, heartbeat], DBC, "ECU")
    assert found["ECU_Command"] == [bytes(command.data)]
    assert found["ECU_Heartbeat"] == [bytes(heartbeat.data)]


@pytest.mark.parametrize("tokens", [
    ["run.mf4", "--into", "ecu", "--case", "II", "-i", "udp_multicast"],
    ["--into", "ecu", "--case", "II", "run.mf4", "-i", "udp_multicast", "--json"],
    ["--case", "II", "--into=ecu", "--speed", "1", "-i", "udp_multicast", "./run.mf4",
     "--figure", "x.png", "--log", "r.log", "--tolerance", "2"],
])
def test_the_node_gets_every_flag_but_the_log_and_replays_own(tokens: list[str]) -> None:
    assert node_tokens(tokens, Path("run.mf4")) == ["--case", "II", "-i", "udp_multicast"]
