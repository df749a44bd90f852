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

Compiled kernels on records, as :mod:`ecu_node.smc`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ecu_node import delay_compensation as flight
from ecu_node.delay_compensation import FLIGHT
from ecu_node.gp_rk4 import gp_rk4_scalar_of
from ecu_node.smc import (
    LAW_TERMS,
    MotorInputs,
    MotorLaw,
    SmcParams,
    motor_inputs,
    rk4_of,
    sliding_law,
    surface_s,
    torque_limit,
)
from hevhil.compiled import f8, fields, jit

SCHEMES = ("group_preserving", "classical_rk4")
CLASSICAL = float(SCHEMES.index("classical_rk4"))
TERMS = (*LAW_TERMS, "s_ahead", "x_pred", "theta_s", "saturated")
# M0; S at the measured state; the observed shaft twist [rad] and its rate at the last step
# (NaN: none yet) [rad/s]; the solution x(t + h); what is in flight; the last step's terms
STATE = np.dtype([*fields("m0", "s", "theta_s", "twist_rate_prev", "x_pred"),
                  ("flight", FLIGHT), ("terms", f8, (len(TERMS),)), ("stepped", f8)])


@dataclass(frozen=True)
class GpSmcParams:
    smc: SmcParams  # the same surface, gains, nominal inertias and compensation as case II
    k_s: float  # Nm/rad, shaft stiffness (at the wheels)
    b_s: float  # Nm s/rad, shaft damping (at the wheels)
    step: float  # s, the step h of Eq. 17-19 (0: the law at the measured state)
    scheme: str = field(default="group_preserving", metadata={"choices": SCHEMES})

    @property
    def horizon(self) -> float:
        """How far the solution reaches: ``h``, or the compensation's horizon when it is on."""
        comp = self.smc.compensation
        return comp.horizon if comp.enabled else self.step


@jit
def horizon(p: Any) -> float:
    comp = p.smc.compensation
    return comp.horizon if comp.enabled != 0.0 else p.step


@jit
def shaft_torque(p: Any, theta_s: float, x: float, w_w: float) -> float:
    """Eq. 16's ``k_s theta_s + b_s (x / (i_0 i_g) - w_w)`` [Nm at the wheels]."""
    return p.k_s * theta_s + p.b_s * (x / p.smc.ratio - w_w)


@jit
def zeta(x: float, tau: float, ctx: Any) -> float:
    """Eq. 18's slope ``zeta(x, tau)`` over the step (tau from now), DBC sign of T_c; the
    twist along its rate from the observed one."""
    f, p, m, theta0, theta_rate = ctx
    smc = p.smc
    j = smc.j_m + (smc.j_e if m.locked else 0.0)
    shaft = shaft_torque(p, theta0 + theta_rate * tau, x, m.w_w)
    return (flight.motor_torque(f, smc.compensation, tau) - smc.b_m * x
            + flight.clutch_torque(f, m.t_c, tau) - shaft / smc.ratio) / j


group_preserving = gp_rk4_scalar_of(zeta)
classical = rk4_of(zeta)


@jit
def gp_reset(s: Any, p: Any, x0: float, x_d0: float, x_d_rate0: float, t_m_now: float) -> None:
    """A new slip phase: M0, the shaft twist that carries the motor torque, bumpless."""
    smc = p.smc
    s.m0 = smc.surface.k * (x0 - x_d0)
    s.theta_s = smc.ratio * (t_m_now - smc.j_m * x_d_rate0) / p.k_s
    flight.reset(s.flight, t_m_now)
    s.twist_rate_prev = np.nan
    s.s = 0.0


@jit
def gp_step(s: Any, p: Any, m: MotorInputs, dt: float) -> float:
    """``T_m`` by Eq. 13 on the GP-RK4 solution of Eq. 16/18, clamped to the motor's limits."""
    smc = p.smc
    twist_rate = m.x / smc.ratio - m.w_w
    if not np.isnan(s.twist_rate_prev):  # the observer: trapezoid since the last step
        s.theta_s += 0.5 * dt * (s.twist_rate_prev + twist_rate)
    s.twist_rate_prev = twist_rate
    flight.observe(s.flight, smc.compensation, m.t_c, m.locked, dt)
    h = horizon(p)
    x_pred = m.x
    ctx = (s.flight, p, m, s.theta_s, twist_rate)
    if h > 0.0 and p.scheme == CLASSICAL:
        x_pred = classical(ctx, m.x, h)
    elif h > 0.0:
        x_pred = group_preserving(m.x, ctx, 0.0, h)[0]
    theta_pred = s.theta_s + twist_rate * h
    shaft = shaft_torque(p, theta_pred, x_pred, m.w_w)
    at = MotorInputs(x_pred, m.x_d + m.x_d_rate * h, m.x_d_rate, m.t + h,
                     flight.clutch_torque(s.flight, m.t_c, h), m.w_w, m.t_load, m.locked)
    u_raw = sliding_law(smc, s.m0, at, shaft, s.terms)
    limit = torque_limit(smc.t_max, smc.p_max, m.x)
    u = min(max(u_raw, -limit), limit)
    flight.commanded(s.flight, smc.compensation, u, dt)
    # .s is the surface at the measured state, as SMC's (the law used the one ahead)
    s.s, s.x_pred = surface_s(smc.surface, s.m0, m.x, m.x_d, m.t), x_pred
    s.terms[8], s.terms[9], s.terms[10] = s.terms[7], x_pred, s.theta_s
    s.terms[11] = 1.0 if u != u_raw else 0.0
    s.stepped = 1.0
    return u


@jit
def _reset(st: np.ndarray, pr: np.ndarray, x0: float, x_d0: float, x_d_rate0: float,
           t_m_now: float) -> None:
    gp_reset(st[0], pr[0], x0, x_d0, x_d_rate0, t_m_now)


@jit
def _step(st: np.ndarray, pr: np.ndarray, m: MotorInputs, dt: float) -> float:
    return gp_step(st[0], pr[0], m, dt)


class GpSlidingModeController(MotorLaw):
    """``step(inputs, dt) -> T_m`` (Eq. 13 on the GP-RK4 solution of Eq. 16/18)."""

    TERMS = TERMS

    def __init__(self, params: GpSmcParams, st: np.ndarray | None = None) -> None:
        super().__init__(params, params.smc.surface, STATE, st)

    theta_s = property(lambda self: float(self.st[0]["theta_s"]),
                       lambda self, v: self.st[0].__setitem__("theta_s", v),
                       doc="rad, the observed shaft twist")
    x_pred = property(lambda self: float(self.st[0]["x_pred"]), doc="rad/s, x(t + h)")

    @property
    def twist_rate_prev(self) -> float | None:
        """rad/s, x/(i0 ig) - w_w at the last step (None before the first)."""
        value = float(self.st[0]["twist_rate_prev"])
        return None if np.isnan(value) else value

    @twist_rate_prev.setter
    def twist_rate_prev(self, value: float | None) -> None:
        self.st[0]["twist_rate_prev"] = np.nan if value is None else value

    def reset(self, x0: float, x_d0: float, x_d_rate0: float, t_m_now: float) -> None:
        """A new slip phase: M0, the shaft twist that carries the motor torque, bumpless."""
        _reset(self.st, self.pr, float(x0), float(x_d0), float(x_d_rate0), float(t_m_now))

    def step(self, m: MotorInputs, dt: float) -> float:
        return _step(self.st, self.pr, motor_inputs(m), float(dt))
