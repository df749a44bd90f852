"""Fault plans and the frame manipulations behind them, checked against the real decoder."""

from __future__ import annotations

from pathlib import Path

import pytest

from hevhil.errors import ConfigError
from hevhil.protocol.codec import Decoder, Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.fault_plan import FaultHook, corrupt, forge, load_plan
from hevhil.tools.inject import rate_ratios

ROOT = Path(__file__).resolve().parents[2]
T = 2_000_000
COMMAND = {"EngineTorqueReq": 100.0, "MotorTorqueReq": 50.0, "ClutchForceReq": 4000.0,
           "StarterReq": 0, "IgnitionReq": 1, "DriveMode": 5}


@pytest.fixture(scope="module")
def dbc():
    return load_dbc()


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "plan.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("name", ["flood", "junk_and_forgery", "replay_and_masquerade"])
def test_shipped_bus_plans_load(dbc, name: str) -> None:
    assert load_plan(ROOT / "faults" / f"{name}.yaml", dbc, "bus").steps


def test_shipped_inline_plan_loads(dbc) -> None:
    plan = load_plan(ROOT / "faults" / "inline_loss.yaml", dbc, "inline")
    assert [s.action for s in plan.steps] == ["drop", "drop", "delay"] and plan.end == 3.5


@pytest.mark.parametrize(("text", "message"), [
    ("steps: []", "expected a mapping with one key 'steps'"),
    ("steps:\n  - {at: 1, for: 1, action: explode}", "steps[0].action: expected one of drop"),
    ("steps:\n  - {at: 1, for: 1, action: drop, message: ECU_Command}",
     "steps[0].action: drop is not possible here: a third node cannot remove frames"),
    ("steps:\n  - {at: x, for: 1, action: junk, rate_hz: 5}", "steps[0].at: expected a number"),
    ("steps:\n  - {at: 1, for: 1, action: corrupt, message: NoSuch, what: crc}",
     "steps[0].message: expected one of ECU_Command"),
    ("steps:\n  - {at: 1, for: 1, action: freeze, message: PLANT_Speeds, signal: CRC}",
     "steps[0].signal: expected one of EngineSpeed"),
    ("steps:\n  - {at: 1, for: 1, action: flood, id: 5, rate_hz: 10, colour: red}",
     "steps[0].colour: unknown key"),
])
def test_bad_plans_are_one_line_naming_file_and_step(dbc, tmp_path, text, message) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as caught:
        load_plan(path, dbc, "bus")
    assert str(caught.value).startswith(f"{path}: ") and message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_flood_is_not_an_inline_fault(dbc, tmp_path) -> None:
    path = write(tmp_path, "steps:\n  - {at: 1, for: 1, action: flood, id: 5, rate_hz: 10}")
    with pytest.raises(ConfigError, match="only a node on the bus can send"):
        load_plan(path, dbc, "inline")


def stream(dbc, n: int):
    encoder = Encoder(dbc, "ECU_Command")
    return [encoder.encode(COMMAND, step=k) for k in range(n)]


@pytest.mark.parametrize(("what", "kind"), [("crc", "crc"), ("bit", "crc"), ("data_id", "crc")])
def test_corrupted_copies_are_rejected_and_counted(dbc, what: str, kind: str) -> None:
    frames, rx = stream(dbc, 4), Decoder(dbc, "PLANT")
    for k, frame in enumerate(frames):
        assert rx.decode(frame, k * T) is not None
        bad = corrupt(frame, what, dbc, bit=40)
        assert rx.decode(bad, k * T + 1) is None
    assert rx.states["ECU_Command"].counts[kind] == 4 and rx.valid("ECU_Command", 4 * T)


def test_a_counter_jump_passes_the_crc_and_is_a_wrong_sequence(dbc) -> None:
    frames, rx = stream(dbc, 3), Decoder(dbc, "PLANT")
    rx.decode(frames[0], 0)
    jumped = corrupt(frames[1], "counter", dbc)
    assert rx.decode(jumped, T) is None
    state = rx.states["ECU_Command"]
    assert state.counts["wrong_sequence"] == 1 and state.counts["crc"] == 0
    assert not rx.valid("ECU_Command", T)


def test_a_forger_who_front_runs_the_counter_is_accepted(dbc) -> None:
    """E2E finds corruption, not malice: a forged next frame with a correct CRC is used and the
    real one is then REPEATED. This is why the README's threat model says so."""
    frames, rx = stream(dbc, 3), Decoder(dbc, "PLANT")
    rx.decode(frames[0], 0)
    forged = forge(frames[0], dbc, "MotorTorqueReq", 800.0, advance=True)
    assert rx.decode(forged, 1)["MotorTorqueReq"] == 800.0
    assert rx.decode(frames[1], T) is None
    assert rx.states["ECU_Command"].counts["repeated"] == 1


def hook_for(dbc, tmp_path, text: str) -> FaultHook:
    return FaultHook(load_plan(write(tmp_path, text), dbc, "inline"), dbc, "PLANT")


def test_inline_drop_window_and_share(dbc, tmp_path) -> None:
    hook = hook_for(dbc, tmp_path, "steps:\n"
                    "  - {at: 0.0, for: 0.01, action: drop, message: ECU_Command}\n"
                    "  - {at: 0.02, for: 1.0, action: drop, message: ECU_Command, share: 0.5}")
    frames = stream(dbc, 500)
    kept = [len(hook.receive(f, k * 0.002)) for k, f in enumerate(frames)]
    assert kept[:5] == [0] * 5 and kept[5:10] == [1] * 5  # the window, then nothing
    assert 200 < kept[10:].count(0) < 290  # about half of the rest
    assert hook.counts["dropped"] == 5 + kept[10:].count(0)


def test_inline_delay_hands_the_frame_over_later(dbc, tmp_path) -> None:
    hook = hook_for(dbc, tmp_path, "steps:\n"
                    "  - {at: 0, for: 1, action: delay, message: ECU_Command, delay_ms: 3}")
    frame = stream(dbc, 1)[0]
    assert hook.receive(frame, 0.010) == [] and hook.due(0.0125) == []
    assert hook.due(0.013) == [frame]


def test_inline_freeze_holds_the_signal_with_a_correct_crc(dbc, tmp_path) -> None:
    hook = hook_for(dbc, tmp_path, "steps:\n  - {at: 0, for: 1, action: freeze, "
                    "message: ECU_Command, signal: MotorTorqueReq}")
    encoder, rx = Encoder(dbc, "ECU_Command"), Decoder(dbc, "PLANT")
    seen = []
    for k, torque in enumerate((10.0, 20.0, 30.0)):
        (frame,) = hook.receive(encoder.encode({**COMMAND, "MotorTorqueReq": torque}, k), 0.1)
        seen.append(rx.decode(frame, k * T)["MotorTorqueReq"])
    assert seen == [10.0, 10.0, 10.0]


def test_hook_ignores_messages_the_node_does_not_receive(dbc, tmp_path) -> None:
    plan = load_plan(write(tmp_path, "steps:\n  - {at: 0, for: 1, action: drop, "
                           "message: PLANT_Speeds}"), dbc, "inline")
    assert not FaultHook(plan, dbc, "PLANT") and FaultHook(plan, dbc, "ECU")


def test_injector_gives_rates_only_for_messages_its_window_can_measure(dbc) -> None:
    arrivals = {"PLANT_Speeds": [i * 0.002 for i in range(250)],  # 0.5 s at 2 ms
                "PLANT_Heartbeat": [0.0]}  # 1 s cycle: 0.5 s says nothing about it
    assert rate_ratios(arrivals, dbc.cycle_ms, 0.0, 0.5) == {"PLANT_Speeds": 1.0}
    assert rate_ratios(arrivals, dbc.cycle_ms, 0.0, 5.0) == {"PLANT_Speeds": 0.1,
                                                            "PLANT_Heartbeat": 0.2}
