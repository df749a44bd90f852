"""Continuous driveline dynamics inside one clutch state, and its fixed-step RK4.

State vector y (SI): w_e, w_m, w_w [rad/s], theta_s [rad] shaft twist, theta_e [rad]
crank angle, T_lining [degC]. Actuator inputs u = (combustion torque after the lag,
motor torque after the lag, clutch normal force, starter on) are known in closed
form over a step (exact first-order lags), so each RK4 stage gets its own u.
Alongside the state, RK4 integrates the power flows with the same weights, so the
energy books close to the integrator's truncation error.

`make_rates(p)` binds the parameters as closure constants and writes every
component law out in one function: this is the plant's hot loop (4 calls per
1 ms step), and Python function calls and attribute lookups cost more than the
arithmetic. Each law is commented with what it is and why.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from plant_node.clutch import ClutchState
from plant_node.params import Params

State = tuple[float, float, float, float, float, float]
Inputs = tuple[float, float, float, bool]
# rates(y, u, slope, mode, sign) -> (dy/dt, power flows [W], aux torques [Nm])
Rates = Callable[[State, Inputs, float, int, float],
                 tuple[State, tuple[float, ...], tuple[float, ...]]]
POWER_NAMES = ("engine_work", "motor_work", "starter_work", "clutch_loss",
               "shaft_damping_loss", "road_loss", "engine_friction_loss", "grade_work")
AUX_NAMES = ("engine", "engine_instant", "starter", "engine_friction", "motor", "clutch",
             "clutch_capacity", "shaft")
AERO_DIVISOR = 21.15  # Eq. 2 with v in km/h: 2 * 3.6^2 / 1.2255 (air density 1.2255 kg/m^3)
LOCKED, SLIPPING = int(ClutchState.LOCKED), int(ClutchState.SLIPPING)


def road_resistance(p: Params, v: float, slope: float) -> float:
    """Rolling + aerodynamic force [N] opposing speed v [m/s] (as in make_rates)."""
    rolling = p.mass * p.g * p.f_r * math.cos(slope) * math.tanh(v / p.v_roll)
    return rolling + p.drag_area * (3.6 * v) * abs(3.6 * v) / AERO_DIVISOR


def friction_coefficient(p: Params, temp: float) -> float:
    """mu(T) = mu0 (1 - k_mu (T - T_ref)) clipped to [mu_min, mu_max]; mu0 if thermal is off."""
    if not p.thermal_on:
        return p.mu0
    return min(p.mu_max, max(p.mu_min, p.mu0 * (1.0 - p.k_mu * (temp - p.t_ref))))


def make_rates(p: Params) -> Rates:  # one flat hot-loop function, long on purpose
    j_e, j_m, j_v, j_em = p.j_e, p.j_m, p.j_v, p.j_e + p.j_m
    te_max, pe_max, w_gov, w_droop = p.te_max, p.pe_max, p.w_gov, p.w_droop
    w_gov_start = p.w_gov - p.w_droop
    c0, c1, w_fric = p.fric_c0, p.fric_c1, p.w_fric
    st_torque, w_knee, w_off = p.st_torque, p.w_st_knee, p.w_st_off
    tm_max, pm_max = p.tm_max, p.pm_max
    ripple_on, ripple_amp, pulses = p.ripple_on, p.ripple_amp, p.pulses
    i_tot, k_s, b_s, r_w = p.i_tot, p.k_s, p.b_s, p.r_w
    mg, f_r, cda, v_roll = p.mass * p.g, p.f_r, p.drag_area, p.v_roll
    cap_per, h_th, t_amb, c_th = p.cap_per_mu_force, p.h_th, p.t_amb, p.c_th
    thermal_on, mu0, k_mu, t_ref, mu_min, mu_max = (p.thermal_on, p.mu0, p.k_mu, p.t_ref,
                                                    p.mu_min, p.mu_max)
    tanh, sin, cos = math.tanh, math.sin, math.cos

    def rates(y: State, u: Inputs, slope: float, mode: int, sign: float
              ) -> tuple[State, tuple[float, ...], tuple[float, ...]]:
        we, wm, ww, th, the, temp = y
        # engine full-load envelope: 800 Nm, then 162 kW, then the high-idle governor
        limit = te_max
        if we > 0.0:
            if we * te_max > pe_max:
                limit = pe_max / we
            if we > w_gov_start:
                limit *= max(0.0, (w_gov - we) / w_droop)
        t_mean = u[0] if u[0] < limit else limit
        # firing ripple: one sine pulse per firing, zero mean
        t_comb = t_mean * (1.0 + ripple_amp * sin(pulses * the)) if ripple_on else t_mean
        # starter: stall torque to the knee, linear to zero at cut-off (just above idle)
        t_st = 0.0
        if u[3] and we < w_off:
            t_st = st_torque if we <= w_knee else st_torque * (w_off - we) / (w_off - w_knee)
        # friction brakes only: tanh makes it vanish at standstill, never drives backwards
        t_fr = (c0 + c1 * abs(we)) * tanh(we / w_fric)
        # motor envelope: 850 Nm to base speed, 95 kW above
        lim = pm_max / abs(wm) if abs(wm) * tm_max > pm_max else tm_max
        t_m = max(-lim, min(lim, u[1]))
        # shaft: spring and damper between motor side (via i_g i_0) and wheels
        w_rel = wm / i_tot - ww
        ts = k_s * th + b_s * w_rel
        t_load = ts / i_tot
        t_net = t_comb + t_st - t_fr
        # capacity mu(T) F_n R_eff N_c (as friction_coefficient, written out)
        mu = mu0
        if thermal_on:
            mu = mu0 * (1.0 - k_mu * (temp - t_ref))
            mu = mu_max if mu > mu_max else (mu_min if mu < mu_min else mu)
        cap = mu * u[2] * cap_per
        if mode == LOCKED:  # one inertia; tc is the torque that keeps the plates together
            dwe = dwm = (t_net + t_m - t_load) / j_em
            tc = t_net - j_e * dwe
        else:
            tc = sign * cap if mode == SLIPPING else 0.0
            dwe = (t_net - tc) / j_e
            dwm = (tc + t_m - t_load) / j_m
        # road load, Eq. 2 corrected: rolling fades out at standstill, aero with v in km/h
        v = ww * r_w
        v_kmh = 3.6 * v
        f_res = mg * f_r * cos(slope) * tanh(v / v_roll) + cda * v_kmh * abs(v_kmh) / AERO_DIVISOR
        f_grade = mg * sin(slope)
        dww = (ts - r_w * (f_res + f_grade)) / j_v
        # lining: lumped thermal mass heated by the slip power, cooled to ambient
        p_slip = tc * (we - wm)
        dtemp = (abs(p_slip) - h_th * (temp - t_amb)) / c_th
        powers = (t_comb * we, t_m * wm, t_st * we, p_slip, b_s * w_rel * w_rel,
                  f_res * v, t_fr * we, f_grade * v)
        aux = (t_mean, t_comb, t_st, t_fr, t_m, tc, cap, ts)
        return (dwe, dwm, dww, w_rel, we, dtemp), powers, aux

    return rates


def rk4(rates: Rates, y: State, h: float, u3: tuple[Inputs, Inputs, Inputs], slope: float,
        mode: int, sign: float) -> tuple[State, tuple[float, ...]]:
    """One classical RK4 step of size h; u3 = inputs at t, t + h/2, t + h.

    Returns the new state and the energy [J] each power flow delivered over the step.
    Written out per component: tuple comprehensions over six floats cost more here
    than the arithmetic.
    """
    u0, uh, u1 = u3
    hh = 0.5 * h
    y0, y1, y2, y3, y4, y5 = y
    k1, p1, _ = rates(y, u0, slope, mode, sign)
    k2, p2, _ = rates((y0 + hh * k1[0], y1 + hh * k1[1], y2 + hh * k1[2], y3 + hh * k1[3],
                       y4 + hh * k1[4], y5 + hh * k1[5]), uh, slope, mode, sign)
    k3, p3, _ = rates((y0 + hh * k2[0], y1 + hh * k2[1], y2 + hh * k2[2], y3 + hh * k2[3],
                       y4 + hh * k2[4], y5 + hh * k2[5]), uh, slope, mode, sign)
    k4, p4, _ = rates((y0 + h * k3[0], y1 + h * k3[1], y2 + h * k3[2], y3 + h * k3[3],
                       y4 + h * k3[4], y5 + h * k3[5]), u1, slope, mode, sign)
    h6 = h / 6.0
    y_new = (y0 + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
             y1 + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
             y2 + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
             y3 + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
             y4 + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
             y5 + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]))
    work = [h6 * (a + 2.0 * (b + c) + d) for a, b, c, d in zip(p1, p2, p3, p4, strict=True)]
    return y_new, tuple(work)


def kinetic_energy(p: Params, y: State) -> float:
    """Rotational + translational kinetic energy plus the shaft's spring energy [J]."""
    we, wm, ww, th = y[0], y[1], y[2], y[3]
    return 0.5 * (p.j_e * we * we + p.j_m * wm * wm + p.j_v * ww * ww + p.k_s * th * th)
