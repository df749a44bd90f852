"""Delay compensation for the motor laws of cases II and III: NOT the paper's, off by default.

A torque the ECU asks for now acts one CAN control period later and through the motor's lag.
A law can allow for that by evaluating itself at the state its model predicts for then, given
what is already on its way: the motor torque asked for before, through the motor's nominal
first-order lag, and the clutch torque's trend. The paper describes no such thing: its Eq. 13
is a law of the state now, and its GP-SMC solves Eq. 16 forward by its step ``h`` (Eq. 17-19),
with ``u_1`` acting at once (Eq. 16 has no motor lag). It is not to be credited to the
group-preserving scheme either: a classical RK4 in the GP-RK4's place changes no figure in nine
digits, with or without it (README, "What separates case III from case II", measures both).
So it is one option for both laws alike (``delay_compensation.enabled`` in controllers.yaml,
off by default; case II is never left without what case III has): when it is on, SMC (case II)
evaluates Eq. 13 at its own rigid model's solution over the horizon and GP-SMC (case III)
solves Eq. 16 over the same horizon instead of its step ``h``, both under the torque in flight
and the clutch torque extrapolated along its trend.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hevhil.compiled import fields, jit

# What is on its way to the driveline, per motor law: the motor torque believed to be acting
# now and the last command sent [Nm], the clutch torque input at the last step (NaN: none yet)
# and its filtered rate [Nm/s], and whether the clutch was locked then (0/1).
FLIGHT = np.dtype(fields("t_m_model", "t_cmd_prev", "t_c_prev", "t_c_rate", "locked_prev"))
OPTIONAL = ("t_c_prev",)


@dataclass(frozen=True)
class CompensationParams:
    enabled: bool
    horizon: float  # s, the time a torque asked for now needs to act: period + motor lag
    motor_lag: float  # s, the ECU's nominal motor torque time constant
    rate_filter: float  # s, low-pass time constant on the clutch torque's rate


# Off (``enabled`` 0), the motor torque is the command in force, acting at once, and the
# clutch torque is held: Eq. 16 as printed. Call ``observe`` before and ``commanded`` after
# each law step.

@jit
def reset(f: Any, t_m_now: float) -> None:
    """A new slip phase, bumpless from the motor torque asked for now."""
    f.t_m_model = f.t_cmd_prev = t_m_now
    f.t_c_prev, f.t_c_rate, f.locked_prev = math.nan, 0.0, 0.0


@jit
def observe(f: Any, c: Any, t_c: float, locked: bool, dt: float) -> None:
    """The clutch torque's rate, low-passed; restarted when the clutch locks or slips."""
    was_locked = f.locked_prev != 0.0
    if c.enabled == 0.0 or math.isnan(f.t_c_prev) or locked != was_locked or dt <= 0.0:
        f.t_c_rate = 0.0
    else:
        raw = (t_c - f.t_c_prev) / dt
        f.t_c_rate += dt / (c.rate_filter + dt) * (raw - f.t_c_rate)
    f.t_c_prev, f.locked_prev = t_c, 1.0 if locked else 0.0


@jit
def motor_torque(f: Any, c: Any, tau: float) -> float:
    """The motor torque ``tau`` seconds from now [Nm]."""
    if c.enabled == 0.0:
        return f.t_cmd_prev
    lag = max(c.motor_lag, 1e-9)
    return f.t_cmd_prev + (f.t_m_model - f.t_cmd_prev) * math.exp(-tau / lag)


@jit
def clutch_torque(f: Any, t_c: float, tau: float) -> float:
    """The clutch torque ``tau`` seconds from now [Nm] (held when off: its rate stays 0)."""
    return t_c + f.t_c_rate * tau


@jit
def commanded(f: Any, c: Any, u: float, dt: float) -> None:
    """The command just sent: the believed motor torque moves on towards it."""
    decay = math.exp(-dt / max(c.motor_lag, 1e-9))
    f.t_m_model = f.t_cmd_prev + (f.t_m_model - f.t_cmd_prev) * decay
    f.t_cmd_prev = u
