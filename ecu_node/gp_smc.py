"""Case III motor controller: GP-SMC, the paper's Eq. 16-19 around the law of Eq. 13.

The paper (Applied Sciences 2022, 12(16), 8317, Section 3.1.2) rebuilds the motor's model
with the compliant drive shaft (Eq. 16)::

    J_m x' = u_1 - b_m x - T_c - (1 / (i_0 i_g)) [k_s theta_s + b_s (x / (i_0 i_g) - w_w)]
    S = k (x - x_d) - M0 exp(-alpha t) = 0

and solves it with the group-preserving Runge-Kutta of Eq. 17-19, the slope being Eq. 18's
``zeta(x, t)``, the right-hand side over ``J_m``. Where SMC (Eq. 13) takes the driveline beyond
the motor as rigid (``J_w w_w' + b_w w_w + T_L``), GP-SMC takes it as the shaft's torque, so
the law sees the torsion that makes the jerk. The surface, its gains and every other term are
:mod:`ecu_node.smc`'s, shared, so that case II and case III differ only by the model and the
scheme.

Choices the paper leaves open, each with the sentence that leaves it open:

* ``theta_s`` "denotes the torsional displacement of the driveshaft"; it is not measured on the
  bus. An observer integrates its definition, ``theta_s' = x / (i_0 i_g) - w_w``, from the
  measured motor and wheel speeds (trapezoid between control steps), starting at the slip from
  the twist that carries the motor's torque then: ``k_s theta_s(0) = i_0 i_g (T_m - J_m x_d')``.
* "the solution's x_k can be regarded as the control law for the motor": the GP-RK4 solution
  of Eq. 16/18 over one step ``h`` from the measured speed, under the torque already on its way
  to the motor, is the state the law of Eq. 13 is evaluated at (with ``theta_s`` and the surface
  advanced by ``h`` too). ``h`` ("the step size") is the time a torque asked for now needs to
  act: one CAN control period plus the motor's lag (``gp_smc.horizon_s``). Eq. 18 needs the
  clutch torque over the step: it is extrapolated at its measured rate (low-passed, because it
  arrives in 0.5 Nm steps), since the law then acts at ``t_k + h``; the wheel speed is held and
  ``theta_s`` follows its rate at ``t_k``.
* The regulation coefficients ``lambda_k`` of Eq. 19: the group's own stage factors
  (:func:`ecu_node.gp_rk4.gp_rk4_scalar`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from ecu_node.gp_rk4 import gp_rk4_scalar
from ecu_node.smc import MotorInputs, SmcParams, Surface, sliding_law, torque_limit


@dataclass(frozen=True)
class GpSmcParams:
    smc: SmcParams  # the same surface, gains and nominal inertias as case II
    k_s: float  # Nm/rad, shaft stiffness (at the wheels)
    b_s: float  # Nm s/rad, shaft damping (at the wheels)
    horizon: float  # s, the step h of Eq. 17-19
    motor_lag: float  # s, the ECU's belief of the motor torque time constant
    rate_filter: float  # s, low-pass time constant on the clutch torque's rate


@dataclass
class GpSlidingModeController:
    """``step(inputs, dt) -> T_m`` (Eq. 13 on the GP-RK4 solution of Eq. 16/18)."""

    params: GpSmcParams
    surface: Surface = field(init=False)
    theta_s: float = 0.0  # rad, observed shaft twist
    t_m_model: float = 0.0  # Nm, motor torque believed to be acting now
    t_cmd_prev: float = 0.0  # Nm, last command sent
    twist_rate_prev: float | None = None  # rad/s, x/(i0 ig) - w_w at the last step
    t_c_prev: float | None = None  # Nm, the clutch torque input at the last step
    t_c_rate: float = 0.0  # Nm/s, its filtered rate
    locked_prev: bool = False
    s: float = 0.0
    x_pred: float = 0.0
    terms: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.surface = Surface(self.params.smc.surface)

    def reset(self, x0: float, x_d0: float, x_d_rate0: float, t_m_now: float) -> None:
        """A new slip phase: M0, the shaft twist that carries the motor torque, bumpless."""
        p, smc = self.params, self.params.smc
        self.surface.reset(x0, x_d0)
        self.theta_s = smc.ratio * (t_m_now - smc.j_m * x_d_rate0) / p.k_s
        self.t_m_model = self.t_cmd_prev = t_m_now
        self.twist_rate_prev = None
        self.t_c_prev, self.t_c_rate, self.locked_prev = None, 0.0, False
        self.s = 0.0

    def shaft_torque(self, theta_s: float, x: float, w_w: float) -> float:
        """Eq. 16's ``k_s theta_s + b_s (x / (i_0 i_g) - w_w)`` [Nm at the wheels]."""
        p = self.params
        return p.k_s * theta_s + p.b_s * (x / p.smc.ratio - w_w)

    def zeta(self, m: MotorInputs, theta_rate: float) -> Callable[[float, float], float]:
        """Eq. 18's slope ``zeta(x, tau)`` over the horizon (tau from now), torque in flight."""
        p, smc = self.params, self.params.smc
        j = smc.j_m + (smc.j_e if m.locked else 0.0)
        lag = max(p.motor_lag, 1e-9)
        t_m0, t_cmd, theta0, rate = self.t_m_model, self.t_cmd_prev, self.theta_s, self.t_c_rate

        def zeta(x: float, tau: float) -> float:
            t_m = t_cmd + (t_m0 - t_cmd) * math.exp(-tau / lag)
            shaft = self.shaft_torque(theta0 + theta_rate * tau, x, m.w_w)
            return (t_m - smc.b_m * x + m.t_c + rate * tau - shaft / smc.ratio) / j

        return zeta

    def _update_rate(self, m: MotorInputs, dt: float) -> None:
        """The clutch torque's rate, low-passed; restarted when the clutch locks or slips."""
        if self.t_c_prev is None or m.locked != self.locked_prev or dt <= 0.0:
            self.t_c_rate = 0.0
        else:
            raw = (m.t_c - self.t_c_prev) / dt
            self.t_c_rate += dt / (self.params.rate_filter + dt) * (raw - self.t_c_rate)
        self.t_c_prev, self.locked_prev = m.t_c, m.locked

    def step(self, m: MotorInputs, dt: float) -> float:
        p, smc = self.params, self.params.smc
        twist_rate = m.x / smc.ratio - m.w_w
        if self.twist_rate_prev is not None:  # the observer: trapezoid since the last step
            self.theta_s += 0.5 * dt * (self.twist_rate_prev + twist_rate)
        self.twist_rate_prev = twist_rate
        self._update_rate(m, dt)
        h = p.horizon
        x_pred = m.x
        if h > 0.0:
            x_pred, _ = gp_rk4_scalar(m.x, self.zeta(m, twist_rate), 0.0, h)
        theta_pred = self.theta_s + twist_rate * h
        shaft = self.shaft_torque(theta_pred, x_pred, m.w_w)
        ahead = replace(m, x=x_pred, x_d=m.x_d + m.x_d_rate * h, t=m.t + h,
                        t_c=m.t_c + self.t_c_rate * h)
        u_raw, terms = sliding_law(smc, self.surface, ahead, shaft)
        limit = torque_limit(smc.t_max, smc.p_max, m.x)
        u = min(max(u_raw, -limit), limit)
        self._update_torque_model(u, dt)
        # .s is the surface at the measured state, as SMC's (the law used the one ahead)
        self.s, self.x_pred = self.surface.s(m.x, m.x_d, m.t), x_pred
        self.terms = {**terms, "s_ahead": terms["s"], "x_pred": x_pred,
                      "theta_s": self.theta_s, "saturated": float(u != u_raw)}
        return u

    def _update_torque_model(self, u: float, dt: float) -> None:
        decay = math.exp(-dt / max(self.params.motor_lag, 1e-9))
        self.t_m_model = self.t_cmd_prev + (self.t_m_model - self.t_cmd_prev) * decay
        self.t_cmd_prev = u
