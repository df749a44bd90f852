"""Driver model: the wheel torque a driver asks for to follow the drive cycle.

A PI on the vehicle speed error plus a feedforward of the road load and of the cycle's
acceleration, through a first-order pedal lag (a driver's foot is not a step). Its bandwidth
sits well below the driveline's first torsional mode (1.4 Hz locked, 2.3 Hz open): a speed loop
closed through the soft shaft, measured at the wheels and acting at the motor, is stable only if
it has little gain left at the mode (controllers.yaml gives the margins). Stopped with the
cycle at rest, the driver holds the bus (no torque, the PI reset): a stop in a repeated cycle
does not creep backwards on a PI wound up against a speed signal that cannot go below 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ecu_node.params import Nominal, road_torque
from ecu_node.pi import pi_step
from hevhil.compiled import RecordView, f8, fields, jit, params_record, record

TERMS = ("p", "i", "ff", "saturated", "intent", "hold")
OPTIONAL = ("a_smooth", "demand")  # NaN until the first step
# the filtered target acceleration [m/s^2], the demand after the pedal lag [Nm at the wheels],
# the speed error's integral [m], the last step's terms
STATE = np.dtype([*fields("a_smooth", "demand", "integral"), ("terms", f8, (len(TERMS),))])

# At rest, told to stay at rest: below this the bus stands (PLANT_Speeds' VehicleSpeed comes in
# 0.05 km/h steps and stops at 0, so a bus creeping backwards reads 0: a PI on it would wind up).
STANDSTILL = 0.1 / 3.6  # m/s


@dataclass(frozen=True)
class DriverParams:
    kp: float  # Nm per m/s at the wheels
    ki: float  # Nm per m at the wheels
    integral_limit: float  # m, bound on the integrated speed error
    accel_filter: float  # s, low-pass on the cycle's acceleration (a driver eases into changes)
    pedal_lag: float  # s, first-order lag from the driver's intent to the torque demand


@jit
def driver_step(s: Any, p: Any, n: Any, v: float, v_target: float, a_target: float,
                dt: float) -> float:
    """The wheel torque demand [Nm], clamped, anti-windup (p: DriverParams, n: Nominal)."""
    if v_target <= 0.0 and a_target <= 0.0 and v < STANDSTILL:
        return hold(s, a_target)
    if np.isnan(s.a_smooth):
        s.a_smooth = a_target
    s.a_smooth += dt / (p.accel_filter + dt) * (a_target - s.a_smooth)
    # Feedforward: the road load now plus the torque that accelerates the rigid driveline
    # (vehicle, wheels and motor reflected to the wheel) along the cycle's slope.
    ff = road_torque(n, v) + n.j_eq * n.ratio * s.a_smooth * n.ratio / n.r_w
    t_max = (n.engine_t_max + n.motor_t_max) * n.ratio  # both machines flat out
    t_min = -n.motor_t_max * n.ratio  # regenerative braking only
    u, s.integral, p_term, i_term, saturated = pi_step(
        p.kp, p.ki, t_min, t_max, p.integral_limit, s.integral, v_target - v, dt, ff)
    if np.isnan(s.demand):
        s.demand = u
    s.demand += dt / (p.pedal_lag + dt) * (u - s.demand)
    s.terms[0], s.terms[1], s.terms[2], s.terms[3], s.terms[4] = (p_term, i_term, ff,
                                                                  saturated, u)
    s.terms[5] = 0.0
    return s.demand


@jit
def hold(s: Any, a_target: float) -> float:
    """A driver at a stop holds the bus with the service brake (the DBC has no brake
    request): no torque, nothing wound up for the start. At the cycle's start (the bus at
    rest, the target 0) the PI would give 0 all the same."""
    if np.isnan(s.a_smooth):
        s.a_smooth = a_target
    s.integral = 0.0
    s.demand = 0.0
    s.terms[4], s.terms[5] = 0.0, 1.0  # the intent; the hold (p, i, ff: the last step's)
    return 0.0


@jit
def _step(st: np.ndarray, pr: np.ndarray, nr: np.ndarray, v: float, v_target: float,
          a_target: float, dt: float) -> float:
    return driver_step(st[0], pr[0], nr[0], v, v_target, a_target, dt)


def fresh() -> np.ndarray:
    st = record(STATE)
    for name in OPTIONAL:
        st[0][name] = np.nan
    return st


class Driver:
    """``step(v, v_target, a_target, dt) -> wheel torque demand [Nm]``; ``st`` the state
    record (the ECU's own, when it is the ECU's)."""

    def __init__(self, params: DriverParams, nominal: Nominal,
                 st: np.ndarray | None = None) -> None:
        self.params, self.nominal, self.pr = params, nominal, params_record(params)
        self.st = fresh() if st is None else st

    @property
    def demand(self) -> float | None:
        return RecordView(self.st[0], OPTIONAL).demand

    @property
    def pi(self) -> RecordView:
        """The PI's integral (``.pi.integral``)."""
        return RecordView(self.st[0], OPTIONAL)

    @property
    def terms(self) -> dict[str, float]:
        return {name: float(v) for name, v in zip(TERMS, self.st[0]["terms"], strict=True)}

    def step(self, v: float, v_target: float, a_target: float, dt: float) -> float:
        return _step(self.st, self.pr, self.nominal.record, float(v), float(v_target),
                     float(a_target), float(dt))
