"""Mode manager on scripted measurement streams."""

from __future__ import annotations

from ecu_node.mode_manager import Mode, ModeInputs, ModeManager, ModeParams
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.tables import DriveMode

P = ModeParams(v_on=20.0, hysteresis=3.0, idle_rpm=750.0, started_fraction=0.9,
               start_timeout=3.0, sync_time=0.2, slip_timeout=5.0, lock_confirm=0.05,
               lock_blend=0.3, retry_delay=5.0)
DT = 0.002


def run(mm: ModeManager, script, t0: float = 0.0) -> tuple[list[Mode], float]:
    """script: list of (duration s, v km/h, engine rpm, clutch state)."""
    modes, k = [], 0
    for duration, v, rpm, state in script:
        for _ in range(round(duration / DT)):
            modes.append(mm.step(ModeInputs(v, rpm, state), t0 + k * DT))
            k += 1
    return modes, t0 + k * DT


def order(modes: list[Mode]) -> list[Mode]:
    return [m for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]]


def test_full_transition_and_back_to_ev_with_hysteresis() -> None:
    mm = ModeManager(P)
    modes, _ = run(mm, [
        (1.0, 15.0, 0.0, 0),     # EV
        (0.5, 20.0, 300.0, 0),   # trigger: cranking
        (0.3, 20.5, 720.0, 0),   # engine running near idle -> sync (0.2 s) -> slip
        (1.0, 21.0, 900.0, 1),   # slipping
        (0.5, 21.5, 1190.0, 2),  # locked -> lock blend (0.3 s) -> hybrid
        (1.0, 18.0, 1000.0, 2),  # below 20 but within the hysteresis: stays hybrid
        (0.1, 16.9, 950.0, 2),   # below 17: back to EV
    ])
    assert order(modes) == [Mode.EV, Mode.ENGINE_START, Mode.SPEED_SYNC, Mode.CLUTCH_SLIP,
                            Mode.CLUTCH_LOCK, Mode.HYBRID, Mode.EV]
    assert abs(modes.count(Mode.CLUTCH_LOCK) * DT - 0.3) <= DT + 1e-9  # the blend, to one step
    assert abs(modes.count(Mode.SPEED_SYNC) * DT - 0.2) <= DT + 1e-9  # the idle settling


def test_a_lock_counts_once_it_has_held_for_the_confirmation_time() -> None:
    """Plates that touch and break away (LOCKED for 20 ms, then SLIPPING) have not locked; the
    lock after that does, 50 ms after it began."""
    mm = ModeManager(P)
    modes, _ = run(mm, [
        (0.3, 21.0, 720.0, 0),   # start, settle, slip from 0.2 s
        (0.2, 21.0, 900.0, 1),   # slipping
        (0.02, 21.5, 1190.0, 2),  # touch ...
        (0.1, 21.5, 1191.0, 1),  # ... and break away
        (0.3, 21.5, 1192.0, 2),  # locked for good
    ])
    assert order(modes) == [Mode.ENGINE_START, Mode.SPEED_SYNC, Mode.CLUTCH_SLIP,
                            Mode.CLUTCH_LOCK]
    touch_end = round((0.3 + 0.2 + 0.02 + 0.1) / DT)
    assert modes[touch_end - 1] == Mode.CLUTCH_SLIP  # the touch did not end the slip
    assert modes.index(Mode.CLUTCH_LOCK) - touch_end == round(0.05 / DT)


def test_engine_start_timeout_aborts_and_retries_later() -> None:
    mm = ModeManager(P)
    modes, t = run(mm, [(4.0, 21.0, 200.0, 0)])  # engine never reaches 675 r/min
    assert order(modes) == [Mode.ENGINE_START, Mode.EV]
    assert mm.aborts == 1
    assert 3.0 <= modes.index(Mode.EV) * DT <= 3.0 + 2 * DT
    later, _ = run(mm, [(5.0, 21.0, 200.0, 0)], t0=t)
    assert Mode.ENGINE_START in later  # retried after the 5 s delay
    assert later.index(Mode.ENGINE_START) * DT >= 5.0 - (t - 3.0) - 2 * DT


def test_slip_timeout_aborts_to_ev() -> None:
    mm = ModeManager(P)
    modes, _ = run(mm, [(0.1, 21.0, 700.0, 0), (6.0, 21.0, 900.0, 1)])  # never locks
    assert order(modes) == [Mode.ENGINE_START, Mode.SPEED_SYNC, Mode.CLUTCH_SLIP, Mode.EV]
    slip = modes.count(Mode.CLUTCH_SLIP) * DT
    assert 5.0 <= slip <= 5.0 + 2 * DT


def test_speed_drop_during_slip_returns_to_ev() -> None:
    mm = ModeManager(P)
    modes, _ = run(mm, [(0.4, 21.0, 700.0, 1), (0.1, 16.0, 700.0, 1)])
    assert order(modes) == [Mode.ENGINE_START, Mode.SPEED_SYNC, Mode.CLUTCH_SLIP, Mode.EV]


def test_invalid_plant_data_forces_safe_then_ev() -> None:
    mm = ModeManager(P)
    run(mm, [(0.1, 21.0, 700.0, 0)])
    assert mm.step(ModeInputs(21.0, 700.0, 0, plant_valid=False), 1.0) == Mode.SAFE
    assert mm.step(ModeInputs(21.0, 700.0, 0), 1.002) == Mode.EV


def test_the_modes_are_the_dbcs_drive_mode_table() -> None:
    """The mode manager switches on the typed DriveMode that load_dbc checks against the DBC
    (a DBC with another table is refused: tests/bus/test_dbc_loading.py); the table's entries
    beyond the signal's range, RESERVED, are no mode."""
    assert Mode is DriveMode
    assert load_dbc().labels("DriveMode") == {m.name: int(m.value) for m in Mode}
