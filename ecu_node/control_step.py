"""The ECU's control step, compiled: the laws of the modules beside it, wired per mode and case.

`control_step(st, p, cycle, meas, t)` is :class:`ecu_node.ecu.Ecu`'s step (its docstring
says what each case does) as one kernel on two records: the state STATE (each law's own
record nested in it, as the laws' classes hold theirs) and the parameters (`params_record`,
the calibration's dataclasses nested the same way). `meas` is (present, EngineSpeed,
MotorSpeed, VehicleSpeed, ClutchState, ClutchTorque) in DBC units; the answer the
ECU_Command signals in COMMAND's order, clamped to their DBC ranges. The node and the
in-process loop (hevhil.harness) both call it through `Ecu.step`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ecu_node import anti_jerk, clutch_torque, driver, ems, engagement, fuzzy_pi, gp_smc, smc
from ecu_node import mode_manager as mm
from ecu_node.params import KMH, RPM, engine_friction, road_torque
from ecu_node.pi import pi_step
from hevhil.compiled import fields, jit, params_dtype, record
from hevhil.compiled import params_record as dataclass_record
from hevhil.protocol.tables import ClutchState
from hevhil.runtime.drive_cycle import cycle_target

COMMAND = ("EngineTorqueReq", "MotorTorqueReq", "ClutchForceReq", "StarterReq",
           "IgnitionReq", "DriveMode")
MOTOR_LAWS = ("ems", "smc", "gp_smc")
ENGINE_LAWS = ("ems", "fuzzy_pi")
SOURCES = ("estimate", "measured")
# the laws and sources as the parameter record numbers them (their index in the tuples above)
EMS_LAW, GP_LAW = MOTOR_LAWS.index("ems"), MOTOR_LAWS.index("gp_smc")
FUZZY_LAW = ENGINE_LAWS.index("fuzzy_pi")
MEASURED_SOURCE = float(SOURCES.index("measured"))
LOCKED = int(ClutchState.LOCKED)

STATE = np.dtype([
    ("modes", mm.STATE), ("driver", driver.STATE), ("ems", ems.STATE), ("smc", smc.STATE),
    ("gp_smc", gp_smc.STATE), ("fuzzy", fuzzy_pi.STATE), ("damper", anti_jerk.STATE),
    ("clutch", clutch_torque.STATE),
    # the idle governor's integral [rad]; the clutch torque the motor laws take [Nm, DBC
    # sign]; the mode; the last step's time (NaN: none); the command of the last step (SI);
    # when the slip began (t = 0 of Eq. 12); the last net engine torque asked for and the one
    # believed to act (through its lag) [Nm]; the engine speed target [rad/s]; the active
    # motor law's sliding variable [rad/s]; whether the plant data was valid
    *fields("idle_integral", "t_c", "mode", "t_prev", "engine", "motor", "force", "starter",
            "ignition", "slip_t0", "engine_net", "engine_model", "w_e_target", "s",
            "valid")])
LIMITS = ("engine_lo", "engine_hi", "motor_lo", "motor_hi", "force_lo", "force_hi")
TOP = ("idle_kp", "idle_ki", "idle_limit", "idle_max", "damper_gain", "damper_filter",
       "source", "motor_law", "engine_law", "period", *LIMITS)


def fresh_state() -> np.ndarray:
    """The state before the first step: nothing observed yet."""
    st = record(STATE)
    s = st[0]
    s["t_prev"] = math.nan
    s["modes"]["retry_at"], s["modes"]["locked_since"] = -math.inf, math.nan
    s["driver"]["a_smooth"] = s["driver"]["demand"] = math.nan
    for law in ("smc", "gp_smc"):
        s[law]["flight"]["t_c_prev"] = math.nan
    s["gp_smc"]["twist_rate_prev"] = math.nan
    s["fuzzy"]["e_prev"] = math.nan
    s["valid"] = 1.0  # no plant data judged invalid yet (ECU_Status before the first step)
    return st


def params_record(parts: dict[str, Any], nominal: np.ndarray, top: dict[str, float]
                  ) -> np.ndarray:
    """The parameter record: each part's dataclass nested by name, the nominal data, then
    the top-level numbers (TOP)."""
    dtype = np.dtype([*((name, params_dtype(obj)) for name, obj in parts.items()),
                      ("nominal", nominal.dtype), *fields(*TOP)])
    rec = record(dtype)
    for name, obj in parts.items():
        rec[0][name] = dataclass_record(obj)[0]
    rec[0]["nominal"] = nominal[0]
    for name in TOP:
        rec[0][name] = top[name]
    return rec


@jit
def engine_request(s: Any, p: Any, net: float, w_e: float) -> float:
    """Net (brake) torque to the plant's indicated request: add the nominal friction."""
    s.engine_net = net
    return net + engine_friction(p.nominal, w_e)


@jit
def motor_law(s: Any, p: Any, w_m: float, v: float, locked: bool, t: float, v_ref: float,
              a_ref: float, dt: float) -> float:
    """Case II/III motor torque on the surface of Eq. 12 (t from the slip's start)."""
    n = p.nominal
    m = smc.MotorInputs(w_m, v_ref / n.r_w * n.ratio, a_ref / n.r_w * n.ratio, t - s.slip_t0,
                        s.t_c, v / n.r_w, road_torque(n, v), locked)
    if p.motor_law == GP_LAW:
        u = gp_smc.gp_step(s.gp_smc, p.gp_smc, m, dt)
        s.s = s.gp_smc.s
    else:
        u = smc.smc_step(s.smc, p.smc, m, dt)
        s.s = s.smc.s
    return u


@jit
def hybrid(s: Any, p: Any, w_e: float, w_m: float, dt: float, demand: float
           ) -> tuple[float, float, float]:
    """(engine, motor, force): the EMS's split, the clutch towards its full clamp."""
    s.w_e_target = 0.0
    split = ems.hybrid(s.ems, p.ems, demand, w_m, dt, s.engine_model)
    force = engagement.toward_full_clamp(p.clutch, s.force, dt)
    return engine_request(s, p, split.engine, w_e), split.motor, force


@jit
def slip(s: Any, p: Any, w_e: float, w_m: float, v: float, locked: bool, t: float, dt: float,
         demand: float, v_ref: float, a_ref: float) -> tuple[float, float, float]:
    """(engine, motor, force) while the clutch slips: Table 4's laws, the fixed ramp."""
    force = engagement.ramp_force(p.clutch, t - s.modes.entered)
    split = ems.hybrid(s.ems, p.ems, demand, w_m, dt, s.engine_model)
    if p.engine_law == FUZZY_LAW:
        s.w_e_target = w_m  # "synchronize with the driven plate speed"
        engine = engine_request(s, p, fuzzy_pi.fuzzy_step(s.fuzzy, p.fuzzy, s.w_e_target, w_e,
                                                          dt), w_e)
    else:
        s.w_e_target = 0.0
        engine = engine_request(s, p, split.engine, w_e)
    if p.motor_law == EMS_LAW:
        motor = split.motor
    else:
        motor = motor_law(s, p, w_m, v, locked, t, v_ref, a_ref, dt)
    return engine, motor, force


@jit
def lock_blend(s: Any, p: Any, w_e: float, w_m: float, v: float, locked: bool, t: float,
               dt: float, demand: float, v_ref: float, a_ref: float
               ) -> tuple[float, float, float]:
    """Locked: the EMS takes the engine (rate-limited from where it is) and the motor law
    hands over to the EMS's split over ``lock_blend``."""
    blend = min((t - s.modes.entered) / max(p.mode.lock_blend, 1e-9), 1.0)
    engine, motor, force = hybrid(s, p, w_e, w_m, dt, demand)
    if p.motor_law == EMS_LAW:
        return engine, motor, force
    law = motor_law(s, p, w_m, v, locked, t, v_ref, a_ref, dt)
    return engine, (1.0 - blend) * law + blend * motor, force


@jit
def enter(s: Any, p: Any, mode: int, w_m: float, t: float, table: np.ndarray) -> None:
    """What a new mode starts from."""
    n = p.nominal
    if mode == mm.ENGINE_START:
        s.idle_integral = 0.0
    if mode == mm.CLUTCH_SLIP:
        s.slip_t0 = t
        v_ref, a_ref = cycle_target(table, t)
        x_d, x_d_rate = v_ref / n.r_w * n.ratio, a_ref / n.r_w * n.ratio
        smc.smc_reset(s.smc, p.smc, w_m, x_d, s.motor)
        gp_smc.gp_reset(s.gp_smc, p.gp_smc, w_m, x_d, x_d_rate, s.motor)
        fuzzy_pi.fuzzy_reset(s.fuzzy)
        s.ems.engine = s.engine_net  # the split from the idle governor's torque
    if mode == mm.CLUTCH_LOCK and p.engine_law == FUZZY_LAW:
        s.ems.engine = s.engine_net  # from the fuzzy PI's last torque


@jit
def command(s: Any, p: Any, mode: int, w_e: float, w_m: float, v: float, locked: bool,
            t: float, dt: float, demand: float, v_ref: float, a_ref: float
            ) -> tuple[float, float, float, float]:
    """(engine, motor, force, starter) of one mode (the ignition is on unless EV or SAFE)."""
    if mode == mm.SAFE:  # torques to zero, clutch open
        return 0.0, 0.0, 0.0, 0.0
    if mode == mm.EV:
        s.w_e_target = 0.0
        return 0.0, ems.ev(p.ems, demand, w_m).motor, 0.0, 0.0
    if mode == mm.ENGINE_START or mode == mm.SPEED_SYNC:
        # The starter drags the engine to idle and it fires; the clutch stays open until the
        # engine runs at idle (the paper: "The starting motor will start the engine at idle
        # speed, and then the clutch is locked").
        s.w_e_target = p.mode.idle_rpm * RPM
        net, s.idle_integral, _, _, _ = pi_step(p.idle_kp, p.idle_ki, -p.idle_max, p.idle_max,
                                                p.idle_limit, s.idle_integral,
                                                s.w_e_target - w_e, dt, 0.0)
        engine = engine_request(s, p, net, w_e)
        return (engine, ems.ev(p.ems, demand, w_m).motor, 0.0,
                1.0 if mode == mm.ENGINE_START else 0.0)
    if mode == mm.CLUTCH_SLIP:
        e, m, f = slip(s, p, w_e, w_m, v, locked, t, dt, demand, v_ref, a_ref)
    elif mode == mm.CLUTCH_LOCK:
        e, m, f = lock_blend(s, p, w_e, w_m, v, locked, t, dt, demand, v_ref, a_ref)
    else:
        e, m, f = hybrid(s, p, w_e, w_m, dt, demand)
    return e, m, f, 0.0


@jit
def clamp(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


@jit
def outputs(s: Any, p: Any) -> tuple[float, float, float, float, float, float]:
    """The ECU_Command signals (COMMAND's order) of the command held, in their DBC ranges."""
    engine = s.engine if s.ignition != 0.0 else 0.0
    return (clamp(engine, p.engine_lo, p.engine_hi), clamp(s.motor, p.motor_lo, p.motor_hi),
            clamp(s.force, p.force_lo, p.force_hi), s.starter, s.ignition, s.mode)


@jit
def step(s: Any, p: Any, table: np.ndarray, meas: tuple[float, float, float, float, float,
                                                       float], t: float
         ) -> tuple[float, float, float, float, float, float]:
    """One control step at time t on the records `s` and `p` (see the module docstring)."""
    n = p.nominal
    dt = p.period if math.isnan(s.t_prev) or t <= s.t_prev else t - s.t_prev
    s.t_prev = t
    clutch_torque.advance(s.clutch, p.clutch_model, s.force, dt)  # asked over the last step
    present, rpm_e, rpm_m, v_kmh, state, t_c = meas
    valid = present != 0.0
    for value in meas:
        valid = valid and math.isfinite(value)
    s.valid = 1.0 if valid else 0.0
    w_e, w_m, v, clutch = rpm_e * RPM, rpm_m * RPM, v_kmh * KMH, int(state)
    if not valid:
        mode = mm.mode_step(s.modes, p.mode, 0.0, 0.0, 0, False, t)
        s.engine = s.motor = s.force = s.starter = s.ignition = s.w_e_target = 0.0
        s.mode = mode
        return outputs(s, p)
    mode = mm.mode_step(s.modes, p.mode, v / KMH, w_e / RPM, clutch, True, t)
    if mode != int(s.mode):
        enter(s, p, mode, w_m, t, table)
    s.mode = mode
    v_ref, a_ref = cycle_target(table, t)
    demand = driver.driver_step(s.driver, p.driver, n, v, v_ref, a_ref, dt) / n.ratio
    decay = math.exp(-dt / max(n.engine_lag, 1e-9))  # the engine torque believed to act
    s.engine_model = s.engine_net + (s.engine_model - s.engine_net) * decay
    locked = clutch == LOCKED
    # Eq. 3's T_c as the ECU knows it (ecu_node.clutch_torque): locked, the engine's net
    # torque as the ECU models it, whichever the source (a measured clutch torque would then
    # move with the motor torque at once, closing a fast loop through the clutch); slipping,
    # Eq. 3 on the ECU's own clamp-force command, or the bus's ClutchTorque (measured).
    if p.source == MEASURED_SOURCE and not locked:
        s.t_c = t_c
    else:
        s.t_c = clutch_torque.torque(s.clutch, p.clutch_model, clutch, w_e, w_m,
                                     s.engine_model)
    engine, motor, force, starter = command(s, p, mode, w_e, w_m, v, locked, t, dt, demand,
                                            v_ref, a_ref)
    if p.damper_gain > 0.0:  # the optional active damper (not the paper's)
        motor += anti_jerk.damper_step(s.damper, p.damper_gain, p.damper_filter, w_m,
                                       v / n.r_w * n.ratio, dt)
    limit = smc.torque_limit(n.motor_t_max, n.motor_p_max, w_m)
    s.engine, s.motor, s.force, s.starter = engine, min(max(motor, -limit), limit), force, starter
    s.ignition = 0.0 if mode == mm.EV or mode == mm.SAFE else 1.0
    return outputs(s, p)


@jit
def control_step(st: np.ndarray, pr: np.ndarray, table: np.ndarray,
                 meas: tuple[float, float, float, float, float, float], t: float
                 ) -> tuple[float, float, float, float, float, float]:
    """`step` on one-element records (the call from Python)."""
    return step(st[0], pr[0], table, meas, t)

