"""One plant step, compiled: the commands, the actuators' lags and the clutch as a hybrid system.

`step(st, p, cmd, dt, slope)` advances the state record `st` (STATE) by dt holding the command
`cmd` = (IgnitionReq, StarterReq, EngineTorqueReq, MotorTorqueReq, ClutchForceReq). Inside a
step the dynamics of one clutch state are integrated by RK4 (driveline.py); between and inside
steps this module decides the state. A slip zero crossing inside a step is located (Illinois
regula falsi on the step length), the clutch locks there if the torque fits the static
capacity, and the rest of the step runs in the new state. Break-away is located the same way,
where the holding torque outgrows the static capacity: no smoothed sign, no chattering, no
one-step lag in either switch.

The state record holds y = (w_e, w_m, w_w, theta_s, theta_e, lining_temp) by name, the
actuators after their lags (act_*) and their targets (tgt_*), the clutch's mode and slip
sign, the energy books (`work`, in driveline.POWER_NAMES' order) and the step count.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hevhil.compiled import f8, fields, jit
from plant_node.clutch import ClutchState, merge_speeds
from plant_node.driveline import POWER_NAMES, Inputs, State, rates, rk4

UNLOCKED, SLIPPING, LOCKED = (int(ClutchState.UNLOCKED), int(ClutchState.SLIPPING),
                              int(ClutchState.LOCKED))
CLUTCH_LOSS = POWER_NAMES.index("clutch_loss")
SLIP_TOL = 1e-9          # rad/s: slip left at a located lock-up
TORQUE_TOL = 1e-6        # Nm: capacity margin left at a located break-away
EVENT_ITER = 30

STATE = np.dtype([*fields("w_e", "w_m", "w_w", "theta_s", "theta_e", "lining_temp",
                          "act_e", "act_m", "act_f", "tgt_e", "tgt_m", "tgt_f",
                          "starter", "ignition", "mode", "sign", "slope"),
                  ("work", f8, (len(POWER_NAMES),)),
                  *fields("ke0", "k", "dt", "t_base", "unconverged")])


@jit
def state_y(s: Any) -> State:
    return (s.w_e, s.w_m, s.w_w, s.theta_s, s.theta_e, s.lining_temp)


@jit
def set_y(s: Any, y: State) -> None:
    s.w_e, s.w_m, s.w_w, s.theta_s, s.theta_e, s.lining_temp = y


@jit
def firing(s: Any, p: Any) -> bool:
    return s.ignition != 0.0 and s.w_e >= p.w_fire


@jit
def inputs(s: Any, p: Any, t: float) -> Inputs:
    """Actuator outputs at time t into the current step (exact first-order lags)."""
    de, dm, df = math.exp(-t / p.tau_e), math.exp(-t / p.tau_m), math.exp(-t / p.tau_f)
    te, tm, fn = s.tgt_e, s.tgt_m, s.tgt_f
    return (te + (s.act_e - te) * de, tm + (s.act_m - tm) * dm, fn + (s.act_f - fn) * df,
            s.starter)


@jit
def read_commands(s: Any, p: Any, cmd: tuple[float, ...]) -> None:
    ignition, starter, engine, motor, force = cmd
    s.ignition = 1.0 if ignition != 0.0 else 0.0
    s.starter = 1.0 if starter != 0.0 else 0.0
    te = min(p.te_max, max(0.0, engine))
    if not firing(s, p):
        te = 0.0  # no injection: combustion torque is gone at once
        s.act_e = 0.0
    s.tgt_e = te
    s.tgt_m = min(p.tm_max, max(-p.tm_max, motor))
    s.tgt_f = min(p.f_max, max(0.0, force))


@jit
def lock_margin(s: Any, p: Any, y: State, u: Inputs) -> float:
    """Static capacity left over the torque that holds the clutch locked [Nm]."""
    aux = rates(p, y, u, s.slope, LOCKED, 0.0)[2]
    return p.static_ratio * aux[6] - abs(aux[5])


@jit
def break_away(s: Any, p: Any, u: Inputs) -> None:
    """Slip the way the holding torque pushes (kinetic capacity from now on)."""
    s.mode = SLIPPING
    s.sign = math.copysign(1.0, rates(p, state_y(s), u, s.slope, LOCKED, 0.0)[2][5])


@jit
def lock_or_slip(s: Any, p: Any, u: Inputs) -> None:
    """Speeds have met: lock if the torque fits, else slip the way the torque pushes."""
    if lock_margin(s, p, state_y(s), u) >= 0.0:
        w, loss = merge_speeds(s.w_e, s.w_m, p)
        s.work[CLUTCH_LOSS] += loss
        s.w_e = s.w_m = w
        s.mode, s.sign = LOCKED, 0.0
    else:
        break_away(s, p, u)


@jit
def select_state(s: Any, p: Any, u0: Inputs, jumped: bool) -> None:
    """Clutch state for the coming step from the state and inputs at its start."""
    if u0[2] < p.f_open:
        s.mode, s.sign = UNLOCKED, 0.0
    elif s.mode == LOCKED:
        if jumped and lock_margin(s, p, state_y(s), u0) < 0.0:
            break_away(s, p, u0)
    elif abs(s.w_e - s.w_m) <= p.lock_tol:
        lock_or_slip(s, p, u0)
    else:
        s.mode, s.sign = SLIPPING, math.copysign(1.0, s.w_e - s.w_m)


@jit
def rk4_from(s: Any, p: Any, y: State, t0: float, h: float) -> tuple[State, tuple[float, ...]]:
    u3 = (inputs(s, p, t0), inputs(s, p, t0 + 0.5 * h), inputs(s, p, t0 + h))
    return rk4(p, y, h, u3, s.slope, int(s.mode), s.sign)


@jit
def event_value(s: Any, p: Any, y: State, t: float) -> float:
    """g(y, t) > 0 while the current clutch state (slipping or locked) holds."""
    if s.mode == SLIPPING:
        return (y[0] - y[1]) * s.sign
    return lock_margin(s, p, y, inputs(s, p, t))


@jit
def event_after(c: float, ctx: tuple[Any, Any]) -> float:
    """The event function at c into the step, the state integrated there from its start."""
    s, p = ctx
    return event_value(s, p, rk4_from(s, p, state_y(s), 0.0, c)[0], c)


def locate_zero_of(g: Callable[[float, Any], float]) -> Callable[..., tuple[float, bool]]:
    """The zero search for one event function `g(c, ctx)`, compiled with `g` bound in (a
    function passed as an argument would keep the compiled code off the disk cache)."""

    @jit
    def locate_zero(ctx: Any, g_start: float, g_end: float, dt: float, tol: float,
                    iterations: int = EVENT_ITER) -> tuple[float, bool]:
        """Where g(c, ctx) crosses zero in [0, dt], given g(0) = g_start >= 0 > g(dt) =
        g_end: Illinois regula falsi; (the point, whether |g| fell below `tol` within
        `iterations`)."""
        a, fa = 0.0, g_start
        b, fb = dt, g_end
        c, side = b, 0
        for _ in range(iterations):
            c = (a * fb - b * fa) / (fb - fa)
            fc = g(c, ctx)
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

    return locate_zero


locate_event = locate_zero_of(event_after)


@jit
def book(s: Any, y: State, work: tuple[float, ...]) -> None:
    set_y(s, y)
    for i in range(len(work)):
        s.work[i] += work[i]


@jit
def integrate(s: Any, p: Any, dt: float) -> None:
    """RK4 over the step; a clutch event inside it is located and the rest of the step runs
    in the new state (a search short of its tolerance still ends there, and is counted)."""
    y0 = state_y(s)
    y1, work = rk4_from(s, p, y0, 0.0, dt)
    if s.mode == UNLOCKED or event_value(s, p, y1, dt) >= 0.0:
        book(s, y1, work)
        return
    tol = SLIP_TOL if s.mode == SLIPPING else TORQUE_TOL
    t_c, converged = locate_event((s, p), event_value(s, p, y0, 0.0),
                                  event_value(s, p, y1, dt), dt, tol)
    s.unconverged += 0.0 if converged else 1.0
    y_c, work = rk4_from(s, p, y0, 0.0, t_c)
    book(s, y_c, work)
    u_c = inputs(s, p, t_c)
    if s.mode == SLIPPING:
        lock_or_slip(s, p, u_c)
    else:
        break_away(s, p, u_c)
    if dt - t_c > 0.0:
        y2, work = rk4_from(s, p, state_y(s), t_c, dt - t_c)
        book(s, y2, work)


@jit
def step(st: np.ndarray, params: np.ndarray, cmd: tuple[float, ...],
         dt: float, slope: float) -> float:
    """Advance the plant by dt [s] holding `cmd`; slope [rad], positive uphill. Returns the
    time after the step, counted as steps * dt (never accumulated)."""
    s, p = st[0], params[0]
    starter, act_e, slope_before = s.starter, s.act_e, s.slope
    read_commands(s, p, cmd)
    s.slope = slope
    # The lags are continuous, so only a discrete input jump (starter, fuel cut, slope) can
    # break a lock at the step start; otherwise the event check at the end of the last step
    # already covered this very instant.
    jumped = starter != s.starter or act_e != s.act_e or slope_before != s.slope
    select_state(s, p, inputs(s, p, 0.0), jumped)
    integrate(s, p, dt)
    s.act_e, s.act_m, s.act_f = inputs(s, p, dt)[:3]
    if dt != s.dt:  # a new step size starts a new count from the current time
        s.t_base, s.k, s.dt = s.t_base + s.k * s.dt, 0.0, dt
    s.k += 1.0
    return s.t_base + s.k * s.dt


MEASURED = ("EngineSpeed", "MotorSpeed", "VehicleSpeed", "ClutchState", "ClutchTorque",
            "LoadTorque", "VehicleAccel", "WheelSpeed", "LiningTemp", "EngineOn", "Gear")
RPM_PER_RAD_S = 30.0 / math.pi


@jit
def measure(st: np.ndarray, params: np.ndarray) -> tuple[float, ...]:
    """The PLANT_* signals in MEASURED's order, DBC units, from the state at the end of the
    last step (they cost a derivative evaluation)."""
    s, p = st[0], params[0]
    y = state_y(s)
    dy, _, aux = rates(p, y, inputs(s, p, 0.0), s.slope, int(s.mode), s.sign)
    return (y[0] * RPM_PER_RAD_S, y[1] * RPM_PER_RAD_S, y[2] * p.r_w * 3.6, s.mode, aux[5],
            aux[7] / p.i_tot, dy[2] * p.r_w, y[2] * RPM_PER_RAD_S, y[5],
            1.0 if firing(s, p) else 0.0, p.gear)


@jit
def torques(st: np.ndarray, params: np.ndarray) -> tuple[float, ...]:
    """The actual torques now, in driveline.AUX_NAMES' order (diagnostics and tests)."""
    s, p = st[0], params[0]
    return rates(p, state_y(s), inputs(s, p, 0.0), s.slope, int(s.mode), s.sign)[2]
