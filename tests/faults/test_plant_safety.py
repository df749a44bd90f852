"""The plant's safe state without valid ECU commands, time injected."""

from __future__ import annotations

import pytest

from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.nodes import safe_command
from plant_node.safety import DEFAULT_RAMP_NM_PER_S, CommandGuard, GuardState

DBC = load_dbc()
T = DBC.cycle_ns("ECU_Command")
TICK = 1_000_000  # ns, one plant step
DT = TICK / 1e9
SAFE = safe_command(DBC)
COMMAND = {"EngineTorqueReq": 300.0, "MotorTorqueReq": -120.0, "ClutchForceReq": 9000.0,
           "StarterReq": 0, "IgnitionReq": 1, "DriveMode": 5}


def streamed(guard: CommandGuard, until_ns: int) -> None:
    """Valid commands arriving every T up to `until_ns`, the guard stepped every tick."""
    for now in range(0, until_ns + 1, TICK):
        guard.step(COMMAND, True, now - now % T, now, DT)


def test_valid_command_passes_unchanged() -> None:
    guard = CommandGuard(3 * T, SAFE)
    assert guard.step(COMMAND, True, 0, 0, DT) == COMMAND
    assert guard.state is GuardState.NORMAL and not guard.timeout_flag


def test_no_command_yet_is_zero_torque_open_clutch_and_flagged() -> None:
    guard = CommandGuard(3 * T, SAFE)
    out = guard.step(None, False, None, 0, DT)
    assert out["EngineTorqueReq"] == out["MotorTorqueReq"] == out["ClutchForceReq"] == 0.0
    assert out["DriveMode"] == DBC.code("DriveMode", "SAFE")
    assert guard.state is GuardState.NONE and guard.timeout_flag  # CommandTimeout is raised


def test_invalid_command_is_held_for_the_timeout_then_ramped_down() -> None:
    guard = CommandGuard(3 * T, SAFE)
    streamed(guard, 10 * T)
    last = 10 * T
    for now in range(last + TICK, last + 3 * T, TICK):  # not valid (e.g. wrong sequence)
        assert guard.step(COMMAND, False, last, now, DT) == COMMAND
        assert guard.state is GuardState.HOLD and guard.timeout_flag
    out = guard.step(COMMAND, False, last, last + 3 * T, DT)
    assert guard.state is GuardState.SAFE
    assert guard.latencies_ns == [3 * T]  # safe state exactly 3 cycles after the last frame
    assert out["ClutchForceReq"] == 0.0 and out["StarterReq"] == 0
    step = DEFAULT_RAMP_NM_PER_S * DT
    assert out["EngineTorqueReq"] == pytest.approx(300.0 - step)
    assert out["MotorTorqueReq"] == pytest.approx(-120.0 + step)


def test_ramp_reaches_zero_at_the_stated_rate_and_stays() -> None:
    guard = CommandGuard(3 * T, SAFE, ramp_nm_per_s=1000.0)
    streamed(guard, 0)
    engine = []
    for now in range(3 * T, 3 * T + 400 * TICK, TICK):
        engine.append(guard.step(None, False, 0, now, DT)["EngineTorqueReq"])
    assert engine[0] == pytest.approx(299.0)
    assert engine[299] == 0.0 and engine[298] > 0.0  # 300 Nm at 1 Nm/ms: 300 steps
    assert all(v == 0.0 for v in engine[299:])


def test_resumes_at_once_when_valid_commands_return() -> None:
    guard = CommandGuard(3 * T, SAFE)
    streamed(guard, 0)
    guard.step(None, False, 0, 20 * T, DT)
    assert guard.state is GuardState.SAFE
    back = {**COMMAND, "MotorTorqueReq": 40.0}
    assert guard.step(back, True, 30 * T, 30 * T, DT) == back
    assert guard.resumed == 1 and not guard.timeout_flag
    assert guard.summary()["safe_s"] == pytest.approx(10 * T / 1e9)


def test_a_fresh_but_stale_command_is_not_actuated() -> None:
    """The receiver's timeout is '> 3T'; the guard ends the hold at 3T itself."""
    guard = CommandGuard(3 * T, SAFE)
    streamed(guard, 0)
    guard.step(COMMAND, True, 0, 3 * T, DT)
    assert guard.state is GuardState.SAFE


def test_dbc_mismatch_refuses_at_once_without_hold() -> None:
    guard = CommandGuard(3 * T, SAFE)
    streamed(guard, 4 * T)
    out = guard.step(COMMAND, True, 4 * T, 4 * T + TICK, DT, refuse=True)
    assert guard.state is GuardState.SAFE and out["ClutchForceReq"] == 0.0
    assert out["EngineTorqueReq"] < COMMAND["EngineTorqueReq"]


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="positive"):
        CommandGuard(0, SAFE)
