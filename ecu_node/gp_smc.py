"""Case III motor controller: GP-SMC, the paper's Eq. 16-19 around the law of Eq. 13.

The paper (Applied Sciences 2022, 12(16), 8317, Section 3.1.2): "the differential equations
concerning the vehicle dynamic during the clutch slipping process are reconstructed as"
(Eq. 16)::

    J_m x' = u_1 - b_m x - T_c - (1 / (i_0 i_g)) [k_s theta_s + b_s (x / (i_0 i_g) - w_w)]
    S = k (x - x_d) - M0 exp(-alpha t) = 0

solved by the group-preserving Runge-Kutta of Eq. 17-19, the slope being Eq. 18's
``zeta(x, t)``, the right-hand side over ``J_m``, and "the solution's x_k can be regarded as the
control law for the motor". Eq. 16 and 18 print ``-T_c`` on the motor, as Eq. 1 does (whose
``+T_c`` on the engine makes ``T_c`` the torque on the engine); here ``T_c`` is the DBC's
ClutchTorque, positive from the engine to the driven plate, so the same equation reads ``+T_c``
in the code (the sign of Eq. 13's ``-T_c`` term is discussed in :mod:`ecu_node.smc`).

Choices the paper leaves open, each with the sentence that leaves it open:

* What the law is made of. The paper gives the law of Eq. 13 (SMC) and then the reconstructed
  dynamics of Eq. 16, and does not say how the two combine. Our choice: the law is Eq. 13 with
  its wheel-side bracket ``J_w w_w' + b_w w_w + T_L`` (the rigid driveline beyond the motor)
  replaced by the shaft torque of Eq. 16, ``k_s theta_s + b_s (x / (i_0 i_g) - w_w)``, so the law
  sees the shaft's torsion; every other term, the surface and its gains are :mod:`ecu_node.smc`'s,
  shared, so that case II and case III's motor laws differ by this model and the scheme.
* ``theta_s`` "denotes the torsional displacement of the driveshaft"; it is not measured on the
  bus. An observer integrates its definition, ``theta_s' = x / (i_0 i_g) - w_w``, from the
  measured motor and wheel speeds (trapezoid between control steps), starting at the slip from
  the twist that carries the motor's torque then: ``k_s theta_s(0) = i_0 i_g (T_m - J_m x_d')``.
* "the solution's x_k can be regarded as the control law for the motor": Eq. 16/18 is solved
  from the measured speed over one step ``h`` ("where h is the step size") by the GP-RK4, and
  the law of Eq. 13 is evaluated at that solution ``x(t_k + h)`` (with ``theta_s`` along its
  rate, the surface, ``x_d`` and ``T_c`` at ``t_k + h`` too). ``h`` is one control period
  (``gp_smc.step_s``, 2 ms); ``u_1`` over the step is the command in force, acting at once as in
  Eq. 16 (which has no motor lag), ``T_c`` and ``w_w`` held.
* The regulation coefficients ``lambda_k`` of Eq. 19: the group's own stage factors
  (:func:`ecu_node.gp_rk4.gp_rk4_scalar`). ``gp_smc.scheme: classical_rk4`` solves the same
  step by classical RK4 instead, to measure what the group-preserving scheme itself changes
  (over one step of a few ms of this smooth scalar equation: nothing the metrics show).

Not the paper's: with ``delay_compensation.enabled`` (:mod:`ecu_node.delay_compensation`, off
by default, for case II's SMC alike) the solution spans the time a torque asked for now needs to
act (a control period plus the motor's lag) under the motor torque in flight through its lag
and the clutch torque along its trend. What it gains is its own, not the scheme's (a classical
RK4 for the GP-RK4 changes no figure in nine digits); the README measures each part.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from ecu_node.delay_compensation import InFlight
from ecu_node.gp_rk4 import gp_rk4_scalar
from ecu_node.smc import MotorInputs, SmcParams, Surface, rk4, sliding_law, torque_limit

SCHEMES = ("group_preserving", "classical_rk4")


@dataclass(frozen=True)
class GpSmcParams:
    smc: SmcParams  # the same surface, gains, nominal inertias and compensation as case II
    k_s: float  # Nm/rad, shaft stiffness (at the wheels)
    b_s: float  # Nm s/rad, shaft damping (at the wheels)
    step: float  # s, the step h of Eq. 17-19 (0: the law at the measured state)
    scheme: str = "group_preserving"  # or "classical_rk4" (one of SCHEMES)

    @property
    def horizon(self) -> float:
        """How far the solution reaches: ``h``, or the compensation's horizon when it is on."""
        comp = self.smc.compensation
        return comp.horizon if comp.enabled else self.step


@dataclass
class GpSlidingModeController:
    """``step(inputs, dt) -> T_m`` (Eq. 13 on the GP-RK4 solution of Eq. 16/18)."""

    params: GpSmcParams
    surface: Surface = field(init=False)
    flight: InFlight = field(init=False)
    theta_s: float = 0.0  # rad, observed shaft twist
    twist_rate_prev: float | None = None  # rad/s, x/(i0 ig) - w_w at the last step
    s: float = 0.0
    x_pred: float = 0.0
    terms: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.surface = Surface(self.params.smc.surface)
        self.flight = InFlight(self.params.smc.compensation)

    def reset(self, x0: float, x_d0: float, x_d_rate0: float, t_m_now: float) -> None:
        """A new slip phase: M0, the shaft twist that carries the motor torque, bumpless."""
        p, smc = self.params, self.params.smc
        self.surface.reset(x0, x_d0)
        self.theta_s = smc.ratio * (t_m_now - smc.j_m * x_d_rate0) / p.k_s
        self.flight.reset(t_m_now)
        self.twist_rate_prev = None
        self.s = 0.0

    def shaft_torque(self, theta_s: float, x: float, w_w: float) -> float:
        """Eq. 16's ``k_s theta_s + b_s (x / (i_0 i_g) - w_w)`` [Nm at the wheels]."""
        p = self.params
        return p.k_s * theta_s + p.b_s * (x / p.smc.ratio - w_w)

    def zeta(self, m: MotorInputs, theta_rate: float) -> Callable[[float, float], float]:
        """Eq. 18's slope ``zeta(x, tau)`` over the step (tau from now), DBC sign of T_c."""
        smc = self.params.smc
        j = smc.j_m + (smc.j_e if m.locked else 0.0)
        flight, theta0 = self.flight, self.theta_s

        def zeta(x: float, tau: float) -> float:
            shaft = self.shaft_torque(theta0 + theta_rate * tau, x, m.w_w)
            return (flight.motor_torque(tau) - smc.b_m * x + flight.clutch_torque(m.t_c, tau)
                    - shaft / smc.ratio) / j

        return zeta

    def step(self, m: MotorInputs, dt: float) -> float:
        p, smc = self.params, self.params.smc
        twist_rate = m.x / smc.ratio - m.w_w
        if self.twist_rate_prev is not None:  # the observer: trapezoid since the last step
            self.theta_s += 0.5 * dt * (self.twist_rate_prev + twist_rate)
        self.twist_rate_prev = twist_rate
        self.flight.observe(m.t_c, m.locked, dt)
        h = p.horizon
        x_pred = m.x
        if h > 0.0 and p.scheme == "classical_rk4":
            x_pred = rk4(self.zeta(m, twist_rate), m.x, h)
        elif h > 0.0:
            x_pred, _ = gp_rk4_scalar(m.x, self.zeta(m, twist_rate), 0.0, h)
        theta_pred = self.theta_s + twist_rate * h
        shaft = self.shaft_torque(theta_pred, x_pred, m.w_w)
        ahead = replace(m, x=x_pred, x_d=m.x_d + m.x_d_rate * h, t=m.t + h,
                        t_c=self.flight.clutch_torque(m.t_c, h))
        u_raw, terms = sliding_law(smc, self.surface, ahead, shaft)
        limit = torque_limit(smc.t_max, smc.p_max, m.x)
        u = min(max(u_raw, -limit), limit)
        self.flight.commanded(u, dt)
        # .s is the surface at the measured state, as SMC's (the law used the one ahead)
        self.s, self.x_pred = self.surface.s(m.x, m.x_d, m.t), x_pred
        self.terms = {**terms, "s_ahead": terms["s"], "x_pred": x_pred,
                      "theta_s": self.theta_s, "saturated": float(u != u_raw)}
        return u
