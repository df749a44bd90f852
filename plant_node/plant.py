"""The parallel-HEV plant: one pure, clock-free object stepped by the node loop.

    plant = Plant(vehicle_cfg, initial_speed_kmh=0.0)
    plant.step(commands, dt, slope=0.0)   # commands keyed by ECU_Command signal names
    plant.measurements()                  # keyed by PLANT signal names, DBC units

The clutch is a hybrid system: inside a step the dynamics of one clutch state are
integrated by RK4 (driveline.py); between and inside steps this module decides the
state. A slip zero crossing inside a step is located (Illinois regula falsi on the
step length), the clutch locks there if the torque fits the static capacity, and
the rest of the step runs in the new state. Break-away is located the same way,
where the holding torque outgrows the static capacity: no smoothed sign, no
chattering, no one-step lag in either switch.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from hevhil.config.vehicle import VehicleConfig
from plant_node.clutch import ClutchState, merge_speeds
from plant_node.driveline import (
    AUX_NAMES,
    POWER_NAMES,
    Inputs,
    State,
    kinetic_energy,
    make_rates,
    rk4,
    road_resistance,
)
from plant_node.params import params_from_config
from plant_node.units import kmh_to_m_s, m_s_to_kmh, rad_s_to_rpm

UNLOCKED, SLIPPING, LOCKED = ClutchState.UNLOCKED, ClutchState.SLIPPING, ClutchState.LOCKED
_CLUTCH_LOSS = POWER_NAMES.index("clutch_loss")
_SLIP_TOL = 1e-9          # rad/s: slip left at a located lock-up
_TORQUE_TOL = 1e-6        # Nm: capacity margin left at a located break-away
_EVENT_ITER = 30


@dataclass(frozen=True)
class PlantState:
    """A snapshot of the plant's states in SI units (degC for the lining)."""

    w_e: float
    w_m: float
    w_w: float
    theta_s: float
    theta_e: float
    lining_temp: float
    engine_torque: float   # combustion torque actuator after its lag (before the envelope)
    motor_torque: float    # motor torque after its lag (before the envelope)
    clutch_force: float    # clutch normal force after its lag
    clutch: ClutchState


class Plant:
    """Engine - dry clutch - motor - AMT - final drive - compliant shaft - wheels - road."""

    def __init__(self, vehicle: VehicleConfig | Mapping[str, Any],
                 initial_speed_kmh: float = 0.0) -> None:
        p = self.p = params_from_config(vehicle)
        self._rates = make_rates(p)
        v0 = kmh_to_m_s(initial_speed_kmh)
        ts0 = p.r_w * road_resistance(p, v0, 0.0)  # cruising: shaft pre-twisted by road load
        ww = v0 / p.r_w
        self._y: State = (0.0, ww * p.i_tot, ww, ts0 / p.k_s, 0.0, p.t_amb)
        self._act = [0.0, ts0 / p.i_tot, 0.0]   # engine, motor, force after their lags
        self._tgt = (0.0, 0.0, 0.0)
        self._starter = False
        self._ignition = False
        self._mode, self._sign = UNLOCKED, 0.0
        self._slope = 0.0
        self._work = [0.0] * len(POWER_NAMES)
        self._ke0 = kinetic_energy(p, self._y)
        self._k, self._dt, self._t_base = 0, 0.0, 0.0
        self._decays: dict[float, tuple[float, float, float]] = {}
        self._measured: dict[str, float] | None = None  # of the current state, once asked
        self.unconverged_events = 0  # clutch events located short of their tolerance

    # ---- public API ----------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time [s], counted as steps * dt (never accumulated)."""
        return self._t_base + self._k * self._dt

    @property
    def state(self) -> PlantState:
        engine, motor, force = self._act
        return PlantState(*self._y, engine, motor, force, clutch=self._mode)

    def step(self, commands: Mapping[str, float], dt: float, slope: float = 0.0) -> None:
        """Advance by dt [s] holding the commands; slope [rad], positive uphill."""
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        before = (self._starter, self._act[0], self._slope)
        self._read_commands(commands)
        self._slope = slope
        # The lags are continuous, so only a discrete input jump (starter, fuel cut,
        # slope) can break a lock at the step start; otherwise the event check at the
        # end of the last step already covered this very instant.
        jumped = before != (self._starter, self._act[0], self._slope)
        self._select_state(self._inputs(0.0), jumped)
        self._integrate(dt)
        self._settle_actuators(dt)
        self._count_step(dt)
        self._measured = None

    def measurements(self) -> dict[str, float]:
        """PLANT_* signals in DBC units, from the state at the end of the last step.

        They cost a derivative evaluation, and a node asks for them more than once per state
        (the trace, then the frames), so they are worked out once per step."""
        if self._measured is None:
            self._measured = self._measure()
        return dict(self._measured)

    def _measure(self) -> dict[str, float]:
        p, y = self.p, self._y
        dy, _, aux = self._rates(y, self._inputs(0.0), self._slope, self._mode, self._sign)
        return {
            "EngineSpeed": rad_s_to_rpm(y[0]),
            "MotorSpeed": rad_s_to_rpm(y[1]),
            "VehicleSpeed": m_s_to_kmh(y[2] * p.r_w),
            "ClutchState": int(self._mode),
            "ClutchTorque": aux[5],
            "LoadTorque": aux[7] / p.i_tot,
            "VehicleAccel": dy[2] * p.r_w,
            "WheelSpeed": rad_s_to_rpm(y[2]),
            "LiningTemp": y[5],
            "EngineOn": int(self._firing()),
            "Gear": p.gear,
        }

    def torques(self) -> dict[str, float]:
        """Actual torques [Nm] now (diagnostics and tests; not on the bus)."""
        _, _, aux = self._rates(self._y, self._inputs(0.0), self._slope, self._mode, self._sign)
        out = dict(zip(AUX_NAMES, aux, strict=True))
        out["engine_ripple"] = out.pop("engine_instant") - out["engine"]
        return out

    def energy(self) -> dict[str, float]:
        """Energies [J] since the start: works in, losses out, kinetic now and at start."""
        books = dict(zip(POWER_NAMES, self._work, strict=True))
        books["kinetic"] = kinetic_energy(self.p, self._y)
        books["kinetic_initial"] = self._ke0
        return books

    # ---- commands and actuators ------------------------------------------------------
    def _read_commands(self, c: Mapping[str, float]) -> None:
        p = self.p
        self._ignition = bool(c.get("IgnitionReq", 0))
        self._starter = bool(c.get("StarterReq", 0))
        te = min(p.te_max, max(0.0, float(c.get("EngineTorqueReq", 0.0))))
        if not self._firing():
            te = self._act[0] = 0.0  # no injection: combustion torque is gone at once
        tm = min(p.tm_max, max(-p.tm_max, float(c.get("MotorTorqueReq", 0.0))))
        fn = min(p.f_max, max(0.0, float(c.get("ClutchForceReq", 0.0))))
        self._tgt = (te, tm, fn)

    def _firing(self) -> bool:
        return self._ignition and self._y[0] >= self.p.w_fire

    def _inputs(self, t: float) -> Inputs:
        """Actuator outputs at time t into the current step (exact first-order lags)."""
        de, dm, df = self._decay(t)
        (te0, tm0, f0), (te, tm, fn) = self._act, self._tgt
        return (te + (te0 - te) * de, tm + (tm0 - tm) * dm, fn + (f0 - fn) * df, self._starter)

    def _decay(self, t: float) -> tuple[float, float, float]:
        d = self._decays.get(t)
        if d is None:
            p = self.p
            d = (math.exp(-t / p.tau_e), math.exp(-t / p.tau_m), math.exp(-t / p.tau_f))
            if len(self._decays) < 8:  # keep only the regular stage times
                self._decays[t] = d
        return d

    def _settle_actuators(self, dt: float) -> None:
        self._act = list(self._inputs(dt)[:3])

    def _count_step(self, dt: float) -> None:
        if dt != self._dt:  # a new step size starts a new count from the current time
            self._t_base, self._k, self._dt = self.t, 0, dt
        self._k += 1

    # ---- clutch state logic ----------------------------------------------------------
    def _select_state(self, u0: Inputs, jumped: bool) -> None:
        """Clutch state for the coming step from the state and inputs at its start."""
        p, (we, wm) = self.p, self._y[:2]
        if u0[2] < p.f_open:
            self._mode, self._sign = UNLOCKED, 0.0
        elif self._mode == LOCKED:
            if jumped:
                self._break_away_if_needed(u0)
        elif abs(we - wm) <= p.lock_tol:
            self._lock_or_slip(u0)
        else:
            self._mode, self._sign = SLIPPING, math.copysign(1.0, we - wm)

    def _lock_torque(self, y: State, u: Inputs) -> float:
        return self._rates(y, u, self._slope, LOCKED, 0.0)[2][5]

    def _lock_margin(self, y: State, u: Inputs) -> float:
        """Static capacity left over the torque that holds the clutch locked [Nm]."""
        aux = self._rates(y, u, self._slope, LOCKED, 0.0)[2]
        return self.p.static_ratio * aux[6] - abs(aux[5])

    def _break_away_if_needed(self, u: Inputs) -> None:
        if self._lock_margin(self._y, u) < 0.0:
            self._break_away(u)

    def _break_away(self, u: Inputs) -> None:
        """Slip the way the holding torque pushes (kinetic capacity from now on)."""
        self._mode, self._sign = SLIPPING, math.copysign(1.0, self._lock_torque(self._y, u))

    def _lock_or_slip(self, u: Inputs) -> None:
        """Speeds have met: lock if the torque fits, else slip the way the torque pushes."""
        if self._lock_margin(self._y, u) >= 0.0:
            we, wm, ww, theta_s, theta_e, lining = self._y
            w, loss = merge_speeds(we, wm, self.p)
            self._y = (w, w, ww, theta_s, theta_e, lining)
            self._work[_CLUTCH_LOSS] += loss
            self._mode, self._sign = LOCKED, 0.0
        else:
            self._break_away(u)

    # ---- integration with state events inside the step -------------------------------
    def _rk4(self, y: State, t0: float, h: float) -> tuple[State, tuple[float, ...]]:
        u3 = (self._inputs(t0), self._inputs(t0 + 0.5 * h), self._inputs(t0 + h))
        return rk4(self._rates, y, h, u3, self._slope, self._mode, self._sign)

    def _event_function(self) -> tuple[Callable[[State, float], float], float] | None:
        """g(y, t) > 0 while the current clutch state holds, and its tolerance."""
        if self._mode == SLIPPING:
            s = self._sign
            return (lambda y, t: (y[0] - y[1]) * s), _SLIP_TOL
        if self._mode == LOCKED:
            return (lambda y, t: self._lock_margin(y, self._inputs(t))), _TORQUE_TOL
        return None

    def _integrate(self, dt: float) -> None:
        y1, work = self._rk4(self._y, 0.0, dt)
        event = self._event_function()
        if event is None or event[0](y1, dt) >= 0.0:
            self._book(y1, work)
            return
        t_c = self._locate(event[0], event[1], dt, y1)
        y_c, work = self._rk4(self._y, 0.0, t_c)
        self._book(y_c, work)
        u_c = self._inputs(t_c)
        if self._mode == SLIPPING:
            self._lock_or_slip(u_c)
        else:
            self._break_away(u_c)
        if dt - t_c > 0.0:
            self._book(*self._rk4(self._y, t_c, dt - t_c))

    def _book(self, y: State, work: tuple[float, ...]) -> None:
        self._y = y
        self._work = [a + w for a, w in zip(self._work, work, strict=True)]

    def _locate(self, g: Callable[[State, float], float], tol: float, dt: float,
                y_end: State) -> float:
        """Time into the step where g reaches zero; a search that does not converge within
        `tol` still ends the step there (at the best estimate) and is counted."""
        t, converged = locate_zero(lambda c: g(self._rk4(self._y, 0.0, c)[0], c),
                                   g(self._y, 0.0), g(y_end, dt), dt, tol)
        self.unconverged_events += not converged
        return t


def locate_zero(g: Callable[[float], float], g_start: float, g_end: float, dt: float,
                tol: float, iterations: int = _EVENT_ITER) -> tuple[float, bool]:
    """Where g crosses zero in [0, dt], given g(0) = g_start >= 0 > g(dt) = g_end: Illinois
    regula falsi; (the point, whether |g| fell below `tol` within `iterations`)."""
    a, fa = 0.0, g_start
    b, fb = dt, g_end
    c, side = b, 0
    for _ in range(iterations):
        c = (a * fb - b * fa) / (fb - fa)
        fc = g(c)
        if abs(fc) < tol:
            return c, True
        if fc > 0.0:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
        else:
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
    return c, False
