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


@dataclass(frozen=True)
class CompensationParams:
    enabled: bool
    horizon: float  # s, the time a torque asked for now needs to act: period + motor lag
    motor_lag: float  # s, the ECU's nominal motor torque time constant
    rate_filter: float  # s, low-pass time constant on the clutch torque's rate


@dataclass
class InFlight:
    """What is on its way to the driveline: ``motor_torque(tau)``, ``clutch_torque(t_c, tau)``.

    Off (``enabled`` false), the motor torque is the command in force, acting at once, and the
    clutch torque is held: Eq. 16 as printed. Call ``observe`` before and ``commanded`` after
    each law step.
    """

    params: CompensationParams
    t_m_model: float = 0.0  # Nm, motor torque believed to be acting now
    t_cmd_prev: float = 0.0  # Nm, last command sent
    t_c_prev: float | None = None  # Nm, the clutch torque input at the last step
    t_c_rate: float = 0.0  # Nm/s, its filtered rate
    locked_prev: bool = False

    def reset(self, t_m_now: float) -> None:
        """A new slip phase, bumpless from the motor torque asked for now."""
        self.t_m_model = self.t_cmd_prev = t_m_now
        self.t_c_prev, self.t_c_rate, self.locked_prev = None, 0.0, False

    def observe(self, t_c: float, locked: bool, dt: float) -> None:
        """The clutch torque's rate, low-passed; restarted when the clutch locks or slips."""
        if not self.params.enabled or self.t_c_prev is None or locked != self.locked_prev \
                or dt <= 0.0:
            self.t_c_rate = 0.0
        else:
            raw = (t_c - self.t_c_prev) / dt
            self.t_c_rate += dt / (self.params.rate_filter + dt) * (raw - self.t_c_rate)
        self.t_c_prev, self.locked_prev = t_c, locked

    def motor_torque(self, tau: float) -> float:
        """The motor torque ``tau`` seconds from now [Nm]."""
        if not self.params.enabled:
            return self.t_cmd_prev
        lag = max(self.params.motor_lag, 1e-9)
        return self.t_cmd_prev + (self.t_m_model - self.t_cmd_prev) * math.exp(-tau / lag)

    def clutch_torque(self, t_c: float, tau: float) -> float:
        """The clutch torque ``tau`` seconds from now [Nm] (held when off)."""
        return t_c + self.t_c_rate * tau

    def commanded(self, u: float, dt: float) -> None:
        """The command just sent: the believed motor torque moves on towards it."""
        decay = math.exp(-dt / max(self.params.motor_lag, 1e-9))
        self.t_m_model = self.t_cmd_prev + (self.t_m_model - self.t_cmd_prev) * decay
        self.t_cmd_prev = u
