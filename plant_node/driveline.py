"""Continuous driveline dynamics inside one clutch state, and its fixed-step RK4.

State vector y (SI): w_e, w_m, w_w [rad/s], theta_s [rad] shaft twist, theta_e [rad]
crank angle, T_lining [degC]. Actuator inputs u = (combustion torque after the lag,
motor torque after the lag, clutch normal force, starter on) are known in closed
form over a step (exact first-order lags), so each RK4 stage gets its own u.
Alongside the state, RK4 integrates the power flows with the same weights, so the
energy books close to the integrator's truncation error.

Every function here is a compiled kernel (`hevhil.compiled.jit`) on the parameter record
(`plant_node.params`): this is the plant's hot loop (4 rate evaluations per 1 ms step). Each
component law is written out in `rates` and commented with what it is and why.
"""

from __future__ import annotations

import math
from typing import Any

from hevhil.compiled import jit
from plant_node.clutch import ClutchState

State = tuple[float, float, float, float, float, float]
Inputs = tuple[float, float, float, float]  # engine, motor, force after their lags; starter 0/1
POWER_NAMES = ("engine_work", "motor_work", "starter_work", "clutch_loss",
               "shaft_damping_loss", "road_loss", "engine_friction_loss", "grade_work")
AUX_NAMES = ("engine", "engine_instant", "starter", "engine_friction", "motor", "clutch",
             "clutch_capacity", "shaft")
AERO_DIVISOR = 21.15  # Eq. 2 with v in km/h: 2 * 3.6^2 / 1.2255 (air density 1.2255 kg/m^3)
LOCKED, SLIPPING = int(ClutchState.LOCKED), int(ClutchState.SLIPPING)


@jit
def road_resistance(p: Any, v: float, slope: float) -> float:
    """Rolling + aerodynamic force [N] opposing speed v [m/s] (as in rates)."""
    rolling = p.mass * p.g * p.f_r * math.cos(slope) * math.tanh(v / p.v_roll)
    return rolling + p.drag_area * (3.6 * v) * abs(3.6 * v) / AERO_DIVISOR


@jit
def friction_coefficient(p: Any, temp: float) -> float:
    """mu(T) = mu0 (1 - k_mu (T - T_ref)) clipped to [mu_min, mu_max]; mu0 if thermal is off."""
    if p.thermal_on == 0.0:
        return p.mu0
    return min(p.mu_max, max(p.mu_min, p.mu0 * (1.0 - p.k_mu * (temp - p.t_ref))))


@jit
def rates(p: Any, y: State, u: Inputs, slope: float, mode: int, sign: float
          ) -> tuple[State, tuple[float, ...], tuple[float, ...]]:
    """(dy/dt, power flows [W] in POWER_NAMES' order, torques [Nm] in AUX_NAMES' order)."""
    we, wm, ww, th, the, temp = y
    te_max = p.te_max
    # engine full-load envelope: 800 Nm, then 162 kW, then the high-idle governor
    limit = te_max
    if we > 0.0:
        if we * te_max > p.pe_max:
            limit = p.pe_max / we
        if we > p.w_gov - p.w_droop:
            limit *= max(0.0, (p.w_gov - we) / p.w_droop)
    t_mean = u[0] if u[0] < limit else limit
    # firing ripple: one sine pulse per firing, zero mean
    t_comb = t_mean * (1.0 + p.ripple_amp * math.sin(p.pulses * the)) if p.ripple_on != 0.0 \
        else t_mean
    # starter: stall torque to the knee, linear to zero at cut-off (just above idle)
    t_st = 0.0
    w_knee, w_off = p.w_st_knee, p.w_st_off
    if u[3] != 0.0 and we < w_off:
        t_st = p.st_torque if we <= w_knee else p.st_torque * (w_off - we) / (w_off - w_knee)
    # friction brakes only: tanh makes it vanish at standstill, never drives backwards
    t_fr = (p.fric_c0 + p.fric_c1 * abs(we)) * math.tanh(we / p.w_fric)
    # motor envelope: 850 Nm to base speed, 95 kW above
    lim = p.pm_max / abs(wm) if abs(wm) * p.tm_max > p.pm_max else p.tm_max
    t_m = max(-lim, min(lim, u[1]))
    # shaft: spring and damper between motor side (via i_g i_0) and wheels
    w_rel = wm / p.i_tot - ww
    ts = p.k_s * th + p.b_s * w_rel
    t_load = ts / p.i_tot
    t_net = t_comb + t_st - t_fr
    # capacity mu(T) F_n R_eff N_c (as friction_coefficient, written out)
    mu = p.mu0
    if p.thermal_on != 0.0:
        mu = p.mu0 * (1.0 - p.k_mu * (temp - p.t_ref))
        mu = p.mu_max if mu > p.mu_max else (p.mu_min if mu < p.mu_min else mu)
    cap = mu * u[2] * p.cap_per_mu_force
    j_e = p.j_e
    if mode == LOCKED:  # one inertia; tc is the torque that keeps the plates together
        dwe = dwm = (t_net + t_m - t_load) / (j_e + p.j_m)
        tc = t_net - j_e * dwe
    else:
        tc = sign * cap if mode == SLIPPING else 0.0
        dwe = (t_net - tc) / j_e
        dwm = (tc + t_m - t_load) / p.j_m
    # road load, Eq. 2 corrected: rolling fades out at standstill, aero with v in km/h
    v = ww * p.r_w
    v_kmh = 3.6 * v
    mg = p.mass * p.g
    f_res = mg * p.f_r * math.cos(slope) * math.tanh(v / p.v_roll) \
        + p.drag_area * v_kmh * abs(v_kmh) / AERO_DIVISOR
    f_grade = mg * math.sin(slope)
    dww = (ts - p.r_w * (f_res + f_grade)) / p.j_v
    # lining: lumped thermal mass heated by the slip power, cooled to ambient
    p_slip = tc * (we - wm)
    dtemp = (abs(p_slip) - p.h_th * (temp - p.t_amb)) / p.c_th
    powers = (t_comb * we, t_m * wm, t_st * we, p_slip, p.b_s * w_rel * w_rel,
              f_res * v, t_fr * we, f_grade * v)
    aux = (t_mean, t_comb, t_st, t_fr, t_m, tc, cap, ts)
    return (dwe, dwm, dww, w_rel, we, dtemp), powers, aux


@jit
def rk4(p: Any, y: State, h: float, u3: tuple[Inputs, Inputs, Inputs], slope: float,
        mode: int, sign: float) -> tuple[State, tuple[float, ...]]:
    """One classical RK4 step of size h; u3 = inputs at t, t + h/2, t + h.

    Returns the new state and the energy [J] each power flow delivered over the step.
    Written out per component, as the compiled tuples like it.
    """
    u0, uh, u1 = u3
    hh = 0.5 * h
    y0, y1, y2, y3, y4, y5 = y
    k1, p1, _ = rates(p, y, u0, slope, mode, sign)
    k2, p2, _ = rates(p, (y0 + hh * k1[0], y1 + hh * k1[1], y2 + hh * k1[2], y3 + hh * k1[3],
                       y4 + hh * k1[4], y5 + hh * k1[5]), uh, slope, mode, sign)
    k3, p3, _ = rates(p, (y0 + hh * k2[0], y1 + hh * k2[1], y2 + hh * k2[2], y3 + hh * k2[3],
                       y4 + hh * k2[4], y5 + hh * k2[5]), uh, slope, mode, sign)
    k4, p4, _ = rates(p, (y0 + h * k3[0], y1 + h * k3[1], y2 + h * k3[2], y3 + h * k3[3],
                       y4 + h * k3[4], y5 + h * k3[5]), u1, slope, mode, sign)
    h6 = h / 6.0
    y_new = (y0 + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
             y1 + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
             y2 + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
             y3 + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
             y4 + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
             y5 + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]))
    work = (h6 * (p1[0] + 2.0 * (p2[0] + p3[0]) + p4[0]),
            h6 * (p1[1] + 2.0 * (p2[1] + p3[1]) + p4[1]),
            h6 * (p1[2] + 2.0 * (p2[2] + p3[2]) + p4[2]),
            h6 * (p1[3] + 2.0 * (p2[3] + p3[3]) + p4[3]),
            h6 * (p1[4] + 2.0 * (p2[4] + p3[4]) + p4[4]),
            h6 * (p1[5] + 2.0 * (p2[5] + p3[5]) + p4[5]),
            h6 * (p1[6] + 2.0 * (p2[6] + p3[6]) + p4[6]),
            h6 * (p1[7] + 2.0 * (p2[7] + p3[7]) + p4[7]))
    return y_new, work


@jit
def kinetic_energy(p: Any, y: State) -> float:
    """Rotational + translational kinetic energy plus the shaft's spring energy [J]."""
    we, wm, ww, th = y[0], y[1], y[2], y[3]
    return 0.5 * (p.j_e * we * we + p.j_m * wm * wm + p.j_v * ww * ww + p.k_s * th * th)
