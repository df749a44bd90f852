"""The ECU's safe state, its mode re-synchronisation and its step clock."""

from __future__ import annotations

import pytest

from ecu_node.ecu import Ecu
from ecu_node.mode_manager import Mode
from ecu_node.protocol import EcuProtocol
from ecu_node.safety import EcuGuard, StepClock, StepPhase, phase_step
from hevhil.config import load_config
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.nodes import safe_command

DBC = load_dbc()
# The shipped DBC's step clock: the step numbers below are chosen for its 8-bit Step, 2 ms
# control period and 1 s plant heartbeat (500 steps).
PHASE = StepPhase(DBC.step_modulo, DBC.control_steps("PLANT_Heartbeat"), DBC.control_period_ns)
HEARTBEAT_STEPS, PHASE_PERIOD = PHASE.heartbeat_steps, PHASE.period
SAFE_OUTPUT = safe_command(DBC)
MS = 1_000_000
CRUISE = {"EngineSpeed": 1200.0, "MotorSpeed": 1200.0, "VehicleSpeed": 22.0,
          "ClutchState": 2, "ClutchTorque": 150.0, "LoadTorque": 100.0, "VehicleAccel": 0.0}


@pytest.fixture()
def guard() -> EcuGuard:
    config = load_config()
    return EcuGuard(Ecu(config, EcuProtocol.from_dbc(DBC), "III"),
                    SAFE_OUTPUT, DBC.code("ClutchState", "LOCKED"))


def test_invalid_plant_data_gives_zero_torque_open_clutch_and_the_flag(guard) -> None:
    guard.step(CRUISE, True, False, 0.0)
    out = guard.step(CRUISE, False, False, 0.002)
    assert out == SAFE_OUTPUT and guard.safe_entries == 1
    assert guard.status()["PlantDataInvalid"] == 1.0 and guard.ecu.mode is Mode.SAFE


def test_dbc_mismatch_refuses_to_actuate_even_with_valid_data(guard) -> None:
    assert guard.step(CRUISE, True, True, 0.0) == SAFE_OUTPUT
    status = guard.status()
    assert status["DbcMismatch"] == 1.0 and status["PlantDataInvalid"] == 1.0


def test_a_locked_clutch_reported_on_return_resumes_hybrid(guard) -> None:
    guard.step(CRUISE, True, False, 10.0)
    guard.step(CRUISE, False, False, 10.002)
    out = guard.step(CRUISE, True, False, 10.004)
    assert guard.ecu.mode is Mode.HYBRID and guard.resyncs == {"HYBRID": 1}
    assert out["IgnitionReq"] == 1.0 and out["DriveMode"] == float(Mode.HYBRID)
    assert out["ClutchForceReq"] > 0.0  # the clamp is held, not released and ramped again
    assert guard.status()["PlantDataInvalid"] == 0.0


def test_an_open_clutch_reported_on_return_resumes_ev(guard) -> None:
    guard.step(CRUISE, True, False, 10.0)
    guard.step(CRUISE, False, False, 10.002)
    opened = {**CRUISE, "ClutchState": 0, "EngineSpeed": 0.0}
    out = guard.step(opened, True, False, 10.004)
    assert guard.ecu.mode is not Mode.SAFE and guard.resyncs == {"EV": 1}
    assert out["ClutchForceReq"] == 0.0


def test_phase_step_solves_both_congruences() -> None:
    for n in range(PHASE_PERIOD // HEARTBEAT_STEPS):
        k = n * HEARTBEAT_STEPS
        assert phase_step(k % 256, PHASE) == k
    assert phase_step(3, PHASE) is None  # no heartbeat step has Step = 3 (mod 4)


def test_clock_unwraps_the_8_bit_step() -> None:
    clock = StepClock(PHASE)
    ks = [clock.on_speeds(s % 256, s * 2 * MS) for s in range(600)]
    assert ks == list(range(600))


def feed(clock: StepClock, k0: int, n: int, t0_ns: int = 0, heartbeats: bool = True) -> None:
    """PLANT_Speeds for steps k0.., each heartbeat 0.1 ms after its step's PLANT_Speeds."""
    for k in range(k0, k0 + n):
        now = t0_ns + (k - k0) * 2 * MS
        clock.on_speeds(k % 256, now)
        if heartbeats and k % HEARTBEAT_STEPS == 0:
            clock.on_heartbeat(now + MS // 10)


def test_rejoin_synchronises_after_two_agreeing_heartbeats() -> None:
    clock = StepClock(PHASE, synchronised=False)
    feed(clock, 7001, 999)  # one heartbeat (k = 7500): not enough
    assert not clock.synchronised
    feed(clock, 8000, 1, t0_ns=999 * 2 * MS)
    assert clock.k == 8000 and clock.resyncs == 1
    assert clock.on_speeds(8001 % 256, 1001 * 2 * MS) == 8001


def test_a_heartbeat_whose_speeds_frame_was_lost_is_not_trusted() -> None:
    clock = StepClock(PHASE, synchronised=False)
    for k in (7499, 7999, 8499):  # the PLANT_Speeds of 7500, 8000 and 8500 were lost
        clock.on_speeds(k % 256, k * 2 * MS)
        assert not clock.on_heartbeat(k * 2 * MS + MS // 10)
    assert not clock.synchronised


def test_a_wrong_phase_is_caught_by_the_second_heartbeat() -> None:
    clock = StepClock(PHASE, synchronised=False)
    for k in (7496, 8000):  # 7497..7500 lost: 7496 looks like a heartbeat step, wrongly
        clock.on_speeds(k % 256, k * 2 * MS)
        assert not clock.on_heartbeat(k * 2 * MS + MS // 10)
    clock.on_speeds(8500 % 256, 8500 * 2 * MS)
    assert clock.on_heartbeat(8500 * 2 * MS + MS // 10) and clock.k == 8500


def test_a_long_loss_unsynchronises_and_the_estimate_picks_the_period() -> None:
    clock = StepClock(PHASE)
    feed(clock, 0, 40_000, heartbeats=False)
    assert clock.k == 39_999
    gap_steps = 1_501  # 3 s of silence: the 8-bit Step wrapped unseen
    feed(clock, 40_000 + gap_steps, 1_000, t0_ns=(40_000 + gap_steps) * 2 * MS)
    assert clock.k == 40_000 + gap_steps + 999  # phase 9500 (mod 32000) + 32000
    assert clock.resyncs == 1


def test_a_late_copy_of_an_answered_step_is_behind_and_does_not_move_the_count() -> None:
    clock = StepClock(PHASE)
    for k in range(300):
        clock.on_speeds(k % 256, k * 2 * MS)
    now = 300 * 2 * MS
    assert clock.behind(298 % 256, now) and clock.behind(299 % 256, now)  # replayed, repeated
    assert not clock.behind(300 % 256, now) and not clock.behind((299 + 100) % 256, now)
    assert not clock.behind(0, now + 3_000 * MS)  # a plant restarted after 3 s starts at 0
    assert clock.k == 299


def test_a_stalled_plant_resuming_at_the_next_step_keeps_the_count() -> None:
    clock = StepClock(PHASE)
    feed(clock, 0, 100, heartbeats=False)
    assert clock.on_speeds(100 % 256, 99 * 2 * MS + 600 * MS) == 100  # 0.6 s late, step + 1
    assert clock.lost_sync == 0


def test_heartbeats_off_the_phase_twice_unsynchronise_the_count() -> None:
    clock = StepClock(PHASE)
    feed(clock, 0, 1001)  # k = 0, 500 and 1000 all fit: the audit is quiet
    assert clock.synchronised and clock.lost_sync == 0
    clock.k = 1003  # as if the count had gone wrong
    for _ in range(2):
        clock.on_heartbeat(0)
    assert not clock.synchronised and clock.lost_sync == 1
