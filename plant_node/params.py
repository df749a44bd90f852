"""Flat, derived plant parameters in SI units, built once from the validated vehicle.yaml.

`Params` is the typed object; `params_record(params)` the numpy record the compiled kernels
read it from (`hevhil.compiled`: every field a float, booleans 0/1). The typed
configuration's sections and the unit conversions are read here, never per step.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hevhil.compiled import params_record
from hevhil.config.schema import checked
from hevhil.config.vehicle import VehicleConfig
from plant_node.units import rpm_to_rad_s


@dataclass(frozen=True, slots=True)
class Params:
    # vehicle and road
    mass: float
    r_w: float
    j_w: float
    j_v: float          # J_w + delta m r_w^2: wheel-side inertia
    g: float
    f_r: float
    drag_area: float
    v_roll: float
    # engine and starter
    j_e: float
    te_max: float
    pe_max: float
    tau_e: float
    w_fire: float
    w_gov: float
    w_droop: float
    fric_c0: float
    fric_c1: float
    w_fric: float
    st_torque: float
    w_st_knee: float
    w_st_off: float
    # motor
    j_m: float
    tm_max: float
    pm_max: float
    tau_m: float
    # clutch and thermal
    cap_per_mu_force: float  # R_eff * N_c: capacity per unit mu and normal force [m]
    mu0: float
    static_ratio: float
    f_max: float
    tau_f: float
    f_open: float
    lock_tol: float
    thermal_on: bool
    c_th: float
    h_th: float
    t_amb: float
    t_ref: float
    k_mu: float
    mu_min: float
    mu_max: float
    # ripple
    ripple_on: bool
    ripple_amp: float
    pulses: int
    # gearbox and shaft
    gear: int
    i_g: float
    i_0: float
    i_tot: float
    k_s: float
    b_s: float


def effective_radius(outer: float, inner: float) -> float:
    """Friction radius of an annular face under uniform pressure."""
    return 2.0 / 3.0 * (outer**3 - inner**3) / (outer**2 - inner**2)


def params_from_config(cfg: VehicleConfig | Mapping[str, Any]) -> Params:
    """The plant's parameters from vehicle.yaml's model (a mapping of its sections, as some
    callers still build one, is checked into that model first)."""
    if not isinstance(cfg, VehicleConfig):
        cfg = checked(VehicleConfig, dict(cfg), "the plant's vehicle")
    veh, road, eng, st = cfg.vehicle, cfg.road, cfg.engine, cfg.starter
    mot, cl, th, rip = cfg.motor, cfg.clutch, cfg.thermal, cfg.ripple
    gb, sh = cfg.gearbox, cfg.shaft
    if not cl.inner_radius < cl.outer_radius:
        raise ValueError("clutch.inner_radius must be below clutch.outer_radius")
    r_w = veh.wheel_radius
    return Params(
        mass=veh.mass, r_w=r_w, j_w=veh.wheel_inertia,
        j_v=veh.wheel_inertia + veh.rotating_mass_factor * veh.mass * r_w**2,
        g=veh.gravity, f_r=road.rolling_coefficient, drag_area=road.drag_area,
        v_roll=road.rolling_smoothing_speed,
        j_e=eng.inertia, te_max=eng.max_torque, pe_max=eng.max_power,
        tau_e=eng.time_constant, w_fire=rpm_to_rad_s(eng.firing_speed_rpm),
        w_gov=rpm_to_rad_s(eng.governor_speed_rpm),
        w_droop=rpm_to_rad_s(eng.governor_droop_rpm),
        fric_c0=eng.friction_c0, fric_c1=eng.friction_c1, w_fric=eng.friction_smoothing_speed,
        st_torque=st.stall_torque, w_st_knee=rpm_to_rad_s(st.knee_speed_rpm),
        w_st_off=rpm_to_rad_s(st.cutoff_speed_rpm),
        j_m=mot.inertia, tm_max=mot.max_torque, pm_max=mot.max_power, tau_m=mot.time_constant,
        cap_per_mu_force=effective_radius(cl.outer_radius, cl.inner_radius)
        * cl.friction_surfaces,
        mu0=cl.mu0, static_ratio=cl.static_ratio, f_max=cl.max_force,
        tau_f=cl.force_time_constant, f_open=cl.open_force, lock_tol=cl.lock_slip_tol,
        thermal_on=th.enabled, c_th=th.heat_capacity, h_th=th.cooling,
        t_amb=th.ambient_degc, t_ref=th.reference_degc, k_mu=th.mu_temp_coeff,
        mu_min=th.mu_min, mu_max=th.mu_max,
        ripple_on=rip.enabled, ripple_amp=rip.amplitude, pulses=rip.pulses_per_rev,
        gear=gb.gear, i_g=gb.ratio, i_0=gb.final_drive,
        i_tot=gb.ratio * gb.final_drive, k_s=sh.stiffness, b_s=sh.damping,
    )


def plant_record(p: Params) -> np.ndarray:
    """The parameters as the kernels read them (a one-element record)."""
    return params_record(p)


def torsional_frequency(p: Params) -> float:
    """Undamped first shaft mode with the clutch open [rad/s]: motor vs wheel side."""
    j1 = p.j_m * p.i_tot**2
    return math.sqrt(p.k_s * (1.0 / j1 + 1.0 / p.j_v))
