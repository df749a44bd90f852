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

from dataclasses import dataclass, field

from ecu_node.params import Nominal
from ecu_node.pi import PI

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


@dataclass
class Driver:
    """``step(v, v_target, a_target, dt) -> wheel torque demand [Nm]``, clamped, anti-windup."""

    params: DriverParams
    nominal: Nominal
    pi: PI = field(init=False)
    a_smooth: float | None = None  # m/s^2, filtered target acceleration
    demand: float | None = None  # Nm at the wheels, after the pedal lag
    terms: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, p = self.nominal, self.params
        t_max = (n.engine_t_max + n.motor_t_max) * n.ratio  # both machines flat out
        t_min = -n.motor_t_max * n.ratio  # regenerative braking only
        self.pi = PI(p.kp, p.ki, t_min, t_max, p.integral_limit)

    def step(self, v: float, v_target: float, a_target: float, dt: float) -> float:
        if v_target <= 0.0 and a_target <= 0.0 and v < STANDSTILL:
            return self._hold(a_target)
        n = self.nominal
        if self.a_smooth is None:
            self.a_smooth = a_target
        self.a_smooth += dt / (self.params.accel_filter + dt) * (a_target - self.a_smooth)
        # Feedforward: the road load now plus the torque that accelerates the rigid driveline
        # (vehicle, wheels and motor reflected to the wheel) along the cycle's slope.
        ff = n.road_torque(v) + n.j_eq * n.ratio * self.a_smooth * n.ratio / n.r_w
        u = self.pi.step(v_target - v, dt, ff)
        if self.demand is None:
            self.demand = u
        self.demand += dt / (self.params.pedal_lag + dt) * (u - self.demand)
        self.terms = {**self.pi.terms, "intent": u}
        return self.demand

    def _hold(self, a_target: float) -> float:
        """A driver at a stop holds the bus with the service brake (the DBC has no brake
        request): no torque, nothing wound up for the start. At the cycle's start (the bus
        at rest, the target 0) the PI would give 0 all the same."""
        self.a_smooth = a_target if self.a_smooth is None else self.a_smooth
        self.pi.reset()
        self.demand = 0.0
        self.terms = {**self.pi.terms, "intent": 0.0, "hold": 1.0}
        return 0.0
