"""Mode manager: the EV -> hybrid transition as a state machine (the DBC's DriveMode values).

    EV --v >= V_e_max--> ENGINE_START --engine near idle--> SPEED_SYNC --settle time-->
    CLUTCH_SLIP --ClutchState LOCKED for lock_confirm--> CLUTCH_LOCK --blend time--> HYBRID

Back to EV (clutch open, engine off) from any driving mode once the vehicle speed falls below
V_e_max - hysteresis. Each transition phase has a timeout: ENGINE_START and CLUTCH_SLIP abort
to EV and the transition is retried only after ``retry_delay`` (no state is held forever).
SAFE is entered whenever plant data is invalid and left to EV once it is valid again.
"""

from __future__ import annotations

from dataclasses import dataclass

from hevhil.protocol.tables import ClutchState, DriveMode

Mode = DriveMode  # the modes are the DBC's DriveMode table (checked against it at load)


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


class ModeManager:
    """``step(meas, t) -> Mode``; ``entered`` is the time the present mode began."""

    def __init__(self, params: ModeParams) -> None:
        self.params = params
        self.mode = Mode.EV
        self.entered = 0.0
        self.aborts = 0
        self._retry_at = -float("inf")
        self._locked_since: float | None = None  # s, start of the present LOCKED run

    def time_in_mode(self, t: float) -> float:
        return t - self.entered

    def step(self, meas: ModeInputs, t: float) -> Mode:
        new = self._next(meas, t)
        if new != self.mode:
            self.mode, self.entered = new, t
            self._locked_since = None
        return self.mode

    def _next(self, m: ModeInputs, t: float) -> Mode:
        p, mode = self.params, self.mode
        if not m.plant_valid:
            return Mode.SAFE
        if mode == Mode.SAFE:
            return Mode.EV
        if mode != Mode.EV and m.vehicle_speed < p.v_on - p.hysteresis:
            return Mode.EV
        dwell = t - self.entered
        if mode == Mode.EV:
            ready = m.vehicle_speed >= p.v_on and t >= self._retry_at
            return Mode.ENGINE_START if ready else mode
        if mode == Mode.ENGINE_START:
            if m.engine_speed >= p.started_fraction * p.idle_rpm:
                return Mode.SPEED_SYNC
            return self._abort(t) if dwell > p.start_timeout else mode
        if mode == Mode.SPEED_SYNC:
            return Mode.CLUTCH_SLIP if dwell >= p.sync_time else mode
        if mode == Mode.CLUTCH_SLIP:
            # Plates that touch and break away at once have not locked: the lock counts once
            # it has held for lock_confirm.
            if m.clutch_state != ClutchState.LOCKED:
                self._locked_since = None
            elif self._locked_since is None:
                self._locked_since = t
            if self._locked_since is not None and t - self._locked_since >= p.lock_confirm:
                return Mode.CLUTCH_LOCK
            return self._abort(t) if dwell > p.slip_timeout else mode
        if mode == Mode.CLUTCH_LOCK:
            return Mode.HYBRID if dwell >= p.lock_blend else mode
        return mode  # HYBRID stays until the speed falls

    def force(self, mode: Mode, t: float) -> None:
        """Take ``mode`` from ``t`` on (re-synchronising to a plant found mid-run)."""
        self.mode, self.entered = Mode(mode), t

    def _abort(self, t: float) -> Mode:
        self.aborts += 1
        self._retry_at = t + self.params.retry_delay
        return Mode.EV
