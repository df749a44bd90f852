"""Mode manager: the EV -> hybrid transition as a state machine (the DBC's DriveMode values).

    EV --v >= V_e_max--> ENGINE_START --engine near idle--> SPEED_SYNC --settle time-->
    CLUTCH_SLIP --ClutchState LOCKED for lock_confirm--> CLUTCH_LOCK --blend time--> HYBRID

Back to EV (clutch open, engine off) from any driving mode once the vehicle speed falls below
V_e_max - hysteresis. Each transition phase has a timeout: ENGINE_START and CLUTCH_SLIP abort
to EV and the transition is retried only after ``retry_delay`` (no state is held forever).
SAFE is entered whenever plant data is invalid and left to EV once it is valid again.

`mode_step` is the machine, a compiled kernel on its state record; `ModeManager` a thin class
over it (the ECU steps its own record with the same kernel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hevhil.compiled import fields, jit, params_record, record
from hevhil.protocol.tables import ClutchState, DriveMode

Mode = DriveMode  # the modes are the DBC's DriveMode table (checked against it at load)
EV, ENGINE_START, SPEED_SYNC, CLUTCH_SLIP, CLUTCH_LOCK, HYBRID, SAFE = (
    int(m) for m in (Mode.EV, Mode.ENGINE_START, Mode.SPEED_SYNC, Mode.CLUTCH_SLIP,
                     Mode.CLUTCH_LOCK, Mode.HYBRID, Mode.SAFE))
LOCKED = int(ClutchState.LOCKED)
# the mode, when it began [s], aborted transitions, when a retry may start [s], the start of
# the present LOCKED run [s] (NaN: none)
STATE = np.dtype(fields("mode", "entered", "aborts", "retry_at", "locked_since"))


@dataclass(frozen=True)
class ModeParams:
    v_on: float  # km/h, V_e_max: start the engine at or above this
    hysteresis: float  # km/h, back to EV below v_on - hysteresis
    idle_rpm: float  # r/min, engine idle speed
    started_fraction: float  # -, engine counts as running at this share of idle
    start_timeout: float  # s, longest cranking before the start is aborted
    sync_time: float  # s, the engine settles at idle before the clutch closes
    slip_timeout: float  # s, longest slip before the engagement is aborted
    lock_confirm: float  # s, how long the clutch must stay locked to count as locked
    lock_blend: float  # s, torque hand-over from the slip controllers to the EMS
    retry_delay: float  # s, wait after an aborted transition before trying again


@dataclass(slots=True)
class ModeInputs:
    vehicle_speed: float  # km/h
    engine_speed: float  # r/min
    clutch_state: int  # ClutchState
    plant_valid: bool = True


@jit
def _abort(s: Any, p: Any, t: float) -> int:
    s.aborts += 1.0
    s.retry_at = t + p.retry_delay
    return EV


@jit
def _next(s: Any, p: Any, v: float, rpm: float, clutch: int, valid: bool, t: float) -> int:
    mode = int(s.mode)
    if not valid:
        return SAFE
    if mode == SAFE:
        return EV
    if mode != EV and v < p.v_on - p.hysteresis:
        return EV
    dwell = t - s.entered
    if mode == EV:
        ready = v >= p.v_on and t >= s.retry_at
        return ENGINE_START if ready else mode
    if mode == ENGINE_START:
        if rpm >= p.started_fraction * p.idle_rpm:
            return SPEED_SYNC
        return _abort(s, p, t) if dwell > p.start_timeout else mode
    if mode == SPEED_SYNC:
        return CLUTCH_SLIP if dwell >= p.sync_time else mode
    if mode == CLUTCH_SLIP:
        # Plates that touch and break away at once have not locked: the lock counts once it
        # has held for lock_confirm.
        if clutch != LOCKED:
            s.locked_since = math.nan
        elif math.isnan(s.locked_since):
            s.locked_since = t
        if not math.isnan(s.locked_since) and t - s.locked_since >= p.lock_confirm:
            return CLUTCH_LOCK
        return _abort(s, p, t) if dwell > p.slip_timeout else mode
    if mode == CLUTCH_LOCK:
        return HYBRID if dwell >= p.lock_blend else mode
    return mode  # HYBRID stays until the speed falls


@jit
def mode_step(s: Any, p: Any, v: float, rpm: float, clutch: int, valid: bool, t: float) -> int:
    """The mode for this step from the vehicle speed [km/h], the engine speed [r/min], the
    clutch state and whether the plant data is valid."""
    new = _next(s, p, v, rpm, clutch, valid, t)
    if new != int(s.mode):
        s.mode, s.entered = new, t
        s.locked_since = math.nan
    return int(s.mode)


@jit
def _step(st: np.ndarray, pr: np.ndarray, v: float, rpm: float, clutch: int, valid: bool,
          t: float) -> int:
    return mode_step(st[0], pr[0], v, rpm, clutch, valid, t)


def fresh() -> np.ndarray:
    st = record(STATE)
    st[0]["retry_at"], st[0]["locked_since"] = -math.inf, math.nan
    return st


class ModeManager:
    """``step(meas, t) -> Mode``; ``entered`` is the time the present mode began; ``st`` the
    state record (the ECU's own, when it is the ECU's)."""

    def __init__(self, params: ModeParams, st: np.ndarray | None = None) -> None:
        self.params, self.pr = params, params_record(params)
        self.st = fresh() if st is None else st

    @property
    def mode(self) -> Mode:
        return Mode(int(self.st[0]["mode"]))

    @property
    def entered(self) -> float:
        return float(self.st[0]["entered"])

    @property
    def aborts(self) -> int:
        return int(self.st[0]["aborts"])

    def time_in_mode(self, t: float) -> float:
        return t - self.entered

    def step(self, meas: ModeInputs, t: float) -> Mode:
        return Mode(_step(self.st, self.pr, float(meas.vehicle_speed), float(meas.engine_speed),
                          int(meas.clutch_state), bool(meas.plant_valid), float(t)))

    def force(self, mode: Mode, t: float) -> None:
        """Take ``mode`` from ``t`` on (re-synchronising to a plant found mid-run)."""
        self.st[0]["mode"], self.st[0]["entered"] = int(Mode(mode)), t
