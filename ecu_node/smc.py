"""Case II motor controller: the sliding-mode law of the paper's Eq. 11-14.

The paper ("A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317), Section 3.1.1:

* Eq. 11: the state is the motor speed ``x``; its ideal trajectory ``x_d = w_wd i_g i_0`` with
  ``w_wd`` the expected wheel speed (here: the drive cycle's target speed over the wheel radius).
* Eq. 12: the sliding surface with the Lagrange function, ``S = k (x - x_d) - M0 exp(-alpha t)``.
* Eq. 13: the law that holds ``dS/dt = 0``, term by term::

      u_1 = J_m x_d' - (J_m / k) M0 alpha exp(-alpha t) + b_m x - T_c - d
            + (1 / (i_0 i_g)) [J_w w_w' + b_w w_w + T_L] - chi theta(s)

* Eq. 14: ``sgn(s)`` replaced by ``theta(s) = s / (|s| + sigma)``.

Choices the paper leaves open, each with the sentence that leaves it open:

* "The appropriate Lagrange function with positive constants M_0 and alpha" (Eq. 8): ``M0 =
  k (x(0) - x_d(0))``, so that ``S(0) = 0`` and there is no reaching phase; ``t`` is counted
  from the start of the slip; ``alpha`` is a gain in controllers.yaml. On ``S = 0`` the motor
  speed is ``x*(t) = x_d(t) + (x(0) - x_d(0)) exp(-alpha t)``: it leaves the speed it had and
  merges into the drive cycle's. This M0 has the sign of ``x(0) - x_d(0)``: it is positive, as
  the paper asks, only when the motor starts above its trajectory, and breaks "positive" when
  it starts below (we keep ``S(0) = 0`` over the sign; the paper's bound of Eq. 9-10 is the
  only place the sign enters).
* What the Lagrange term amounts to here. The motor starts the slip within the driver model's
  tracking error of its trajectory: M0 = +0.125 rad/s in the shipped scenario (cases II and
  III alike). Eq. 13's ``-(J_m/k) M0 alpha exp(-alpha t)`` is then at most 0.33 Nm, and the
  Lagrange function's share of the wheel-side bracket (``J_w w_w'`` on the surface) at most
  13 Nm in case II (none in case III, whose bracket is the shaft torque). So the laws are, in
  effect, a computed torque along the drive cycle (the feedforward terms) plus the boundary-
  layer feedback ``chi theta(s)``, which near ``s = 0`` is a speed feedback of ``chi / sigma``
  (up to 39 Nm in case II, 27 Nm in case III, over the slip and the lock blend); the Lagrange
  function shapes little.
* "d is the disturbance, and it contains the modeling error and parameter perturbation": the
  paper gives no estimator, so ``d = 0`` and the switching term carries what the model misses,
  among it what Eq. 3's nominal mu misses of the lining's (``T_c`` is the ECU's estimate,
  :mod:`ecu_node.clutch_torque`).
* ``w_w'`` of the wheel-side bracket is the wheel acceleration on the surface, ``x*' / (i_0
  i_g)`` (the rigid reading of the bracket, which is what makes it the rigid model); ``w_w`` is
  the measured vehicle speed over the wheel radius; ``T_L`` is Eq. 2 without its ``delta m
  dv/dt`` term, which is folded into ``J_w`` as the vehicle's inertia at the wheels.
* Sign of ``T_c``: Eq. 1 and 16 write the clutch torque as acting on the engine (``+T_c`` there,
  ``-T_c`` on the motor). Solving Eq. 16 for ``u_1`` then gives ``+T_c``, while Eq. 13 prints
  ``-T_c``. Eq. 13's sign cancels the disturbance when ``T_c`` is the torque the clutch puts on
  the driven plate, the DBC's ClutchTorque convention (positive from engine to driven plate),
  which is the one used here throughout.
* Once the clutch is locked (the lock blend) the engine turns with the motor: ``J_m`` becomes
  ``J_m + J_e`` and ``T_c`` is Eq. 3's lock branch, the driving plate's input torque ``T_i``.

The law and the controller's step are compiled kernels on records (`hevhil.compiled`): the
ECU's own step calls them on its state, `SlidingModeController` on a record of its own.

Not the paper's: the delay compensation (:mod:`ecu_node.delay_compensation`, off by default),
the same for case III's GP-SMC.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ecu_node import delay_compensation as flight
from ecu_node.delay_compensation import FLIGHT, CompensationParams
from hevhil.compiled import RecordView, f8, fields, jit, params_record, record
from hevhil.numeric import exact_sum

LAW_TERMS = ("J_m x_d'", "-(J_m/k) M0 alpha exp(-alpha t)", "b_m x", "-T_c", "-d",
             "wheel side", "-chi theta(s)", "s")
TERMS = (*LAW_TERMS, "s_ahead", "x_ahead", "saturated")
# M0 of Eq. 12; S at the measured state; what is in flight; the terms of the last step and
# whether there was one
STATE = np.dtype([*fields("m0", "s"), ("flight", FLIGHT), ("terms", f8, (len(TERMS),)),
                  ("stepped", f8)])


@dataclass(frozen=True)
class SurfaceParams:
    """The sliding surface and reaching term, shared by SMC and GP-SMC (Eq. 12-14)."""

    k: float  # -, slope of the surface
    alpha: float  # 1/s, decay rate of the Lagrange term
    chi: float  # Nm, switching gain
    sigma: float  # boundary layer of theta(s), in the units of S (rad/s, k being a number)


@dataclass(frozen=True)
class SmcParams:
    """Nominal model (SI) and the surface's gains."""

    surface: SurfaceParams
    j_m: float  # kg m^2, motor rotor + driven plate (Eq. 1's J_m)
    j_e: float  # kg m^2, engine + driving plate (joins J_m once locked)
    j_w: float  # kg m^2, wheels plus the vehicle's mass at the wheels (J_w + delta m r_w^2)
    ratio: float  # i_g * i_0, motor shaft to wheel
    b_m: float  # Nm s/rad, motor friction
    b_w: float  # Nm s/rad, tyre damping
    t_max: float  # Nm, motor torque limit
    p_max: float  # W, motor power limit
    compensation: CompensationParams  # not the paper's (ecu_node.delay_compensation)


class MotorInputs(NamedTuple):
    """What the motor law sees at one control step (SI; torques in Nm)."""

    x: float  # rad/s, motor speed (measured)
    x_d: float  # rad/s, ideal trajectory (Eq. 11)
    x_d_rate: float  # rad/s^2, its derivative
    t: float  # s, since the slip began
    t_c: float  # Nm, clutch torque on the driven plate (DBC sign); T_i once locked
    w_w: float  # rad/s, wheel speed (measured)
    t_load: float  # Nm, road load at the wheels (Eq. 2 without delta m dv/dt)
    locked: bool = False  # the lock blend: the engine turns with the motor


@jit
def torque_limit(t_max: float, p_max: float, w: float) -> float:
    """Available torque magnitude at speed ``w``: the torque limit or the power limit."""
    return min(t_max, p_max / max(abs(w), 1e-3))


@jit
def theta(s: float, sigma: float) -> float:
    """Eq. 14: the continuous stand-in for sgn(s)."""
    return s / (abs(s) + sigma)


# Eq. 12 with ``M0 = k (x(0) - x_d(0))``: ``S(0) = 0``, no reaching phase (sp: SurfaceParams).

@jit
def lagrange(sp: Any, m0: float, t: float) -> float:
    """``L(x, t) = M0 exp(-alpha t)`` (Eq. 8)."""
    return m0 * math.exp(-sp.alpha * t)


@jit
def surface_s(sp: Any, m0: float, x: float, x_d: float, t: float) -> float:
    return sp.k * (x - x_d) - lagrange(sp, m0, t)


@jit
def target_rate(sp: Any, m0: float, x_d_rate: float, t: float) -> float:
    """``x*'``: the motor acceleration that keeps ``dS/dt = 0``."""
    return x_d_rate - lagrange(sp, m0, t) * sp.alpha / sp.k


@jit
def sliding_law(p: Any, m0: float, m: MotorInputs, wheel_side: float, terms: np.ndarray
                ) -> float:
    """Eq. 13 at the state and time of ``m`` with the wheel-side torque [Nm at the wheels].

    ``wheel_side`` is Eq. 13's bracket ``J_w w_w' + b_w w_w + T_L`` (SMC) or, for GP-SMC, the
    shaft torque ``k_s theta_s + b_s (x / (i_0 i_g) - w_w)`` of Eq. 16. Returns the unclamped
    torque; its terms (LAW_TERMS' order) go to ``terms``.
    """
    sp = p.surface
    j = p.j_m + (p.j_e if m.locked else 0.0)
    terms[0] = j * m.x_d_rate  # follow the drive cycle's acceleration
    terms[1] = -j / sp.k * lagrange(sp, m0, m.t) * sp.alpha
    terms[2] = p.b_m * m.x  # the motor's own friction
    terms[3] = -m.t_c  # cancel the clutch torque on the driven plate
    terms[4] = 0.0  # -d: no disturbance estimate (see the module docstring)
    terms[5] = wheel_side / p.ratio  # what the driveline beyond the motor takes
    s = surface_s(sp, m0, m.x, m.x_d, m.t)
    terms[6] = -sp.chi * theta(s, sp.sigma)  # hold S = 0 despite model error
    terms[7] = s
    return exact_sum(terms[:7])


def rk4_of(f: Callable[[float, float, Any], float]) -> Callable[[Any, float, float], float]:
    """One classical RK4 step of ``x' = f(x, tau, ctx)`` from ``tau = 0``, compiled with `f`
    bound in (a function passed as an argument would keep the compiled code off the disk
    cache): the compensated SMC's forward model, and GP-SMC's with ``gp_smc.scheme:
    classical_rk4``."""

    @jit
    def rk4(ctx: Any, x: float, h: float) -> float:
        k1 = f(x, 0.0, ctx)
        k2 = f(x + 0.5 * h * k1, 0.5 * h, ctx)
        k3 = f(x + 0.5 * h * k2, 0.5 * h, ctx)
        k4 = f(x + h * k3, h, ctx)
        return x + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)

    return rk4


@jit
def wheel_side(p: Any, m0: float, m: MotorInputs) -> float:
    """Eq. 13's bracket ``J_w w_w' + b_w w_w + T_L`` with ``w_w'`` on the surface."""
    w_w_rate = target_rate(p.surface, m0, m.x_d_rate, m.t) / p.ratio
    return p.j_w * w_w_rate + p.b_w * m.w_w + m.t_load


@jit
def rigid_rate(x: float, tau: float, ctx: Any) -> float:
    """The compensated SMC's own rigid model, ``(J_m + J_w / (i_0 i_g)^2) x' = T_m + T_c -
    (b_w w_w + T_L) / (i_0 i_g) - b_m x``, under the torque in flight."""
    f, p, t_c, j, wheel = ctx
    c = p.compensation
    return (flight.motor_torque(f, c, tau) - p.b_m * x + flight.clutch_torque(f, t_c, tau)
            - wheel) / j


rigid_rk4 = rk4_of(rigid_rate)


@jit
def ahead(s: Any, p: Any, m: MotorInputs) -> MotorInputs:
    """The inputs the law is evaluated at: now, or with the delay compensation the rigid
    model's solution over its horizon."""
    comp = p.compensation
    if comp.enabled == 0.0 or comp.horizon <= 0.0:
        return m
    j = p.j_m + (p.j_e if m.locked else 0.0) + p.j_w / p.ratio**2
    wheel = (p.b_w * m.w_w + m.t_load) / p.ratio
    h = comp.horizon
    x = rigid_rk4((s.flight, p, m.t_c, j, wheel), m.x, h)
    return MotorInputs(x, m.x_d + m.x_d_rate * h, m.x_d_rate, m.t + h,
                       flight.clutch_torque(s.flight, m.t_c, h), m.w_w + (x - m.x) / p.ratio,
                       m.t_load, m.locked)


@jit
def smc_reset(s: Any, p: Any, x0: float, x_d0: float, t_m_now: float) -> None:
    """A new slip phase: M0 from the speeds it starts with."""
    s.m0 = p.surface.k * (x0 - x_d0)
    flight.reset(s.flight, t_m_now)
    s.s = 0.0


@jit
def smc_step(s: Any, p: Any, m: MotorInputs, dt: float) -> float:
    """``T_m`` by Eq. 13 (rigid wheel side), clamped to the motor's limits.

    With the delay compensation on (not the paper's, off by default), the law is evaluated at
    the solution of its own rigid model over the horizon under the torque in flight."""
    flight.observe(s.flight, p.compensation, m.t_c, m.locked, dt)
    at = ahead(s, p, m)
    u_raw = sliding_law(p, s.m0, at, wheel_side(p, s.m0, at), s.terms)
    limit = torque_limit(p.t_max, p.p_max, m.x)
    u = min(max(u_raw, -limit), limit)
    flight.commanded(s.flight, p.compensation, u, dt)
    # .s is the surface at the measured state (the law may have used the one ahead)
    s.s = surface_s(p.surface, s.m0, m.x, m.x_d, m.t)
    s.terms[8], s.terms[9], s.terms[10] = s.terms[7], at.x, 1.0 if u != u_raw else 0.0
    s.stepped = 1.0
    return u


@jit
def _reset(st: np.ndarray, pr: np.ndarray, x0: float, x_d0: float, t_m_now: float) -> None:
    smc_reset(st[0], pr[0], x0, x_d0, t_m_now)


@jit
def _step(st: np.ndarray, pr: np.ndarray, m: MotorInputs, dt: float) -> float:
    return smc_step(st[0], pr[0], m, dt)


def fresh(dtype: np.dtype[Any]) -> np.ndarray:
    """A new law record: nothing observed yet (NaN where the law tells "none" by it)."""
    st = record(dtype)
    st[0]["flight"]["t_c_prev"] = np.nan
    if "twist_rate_prev" in (dtype.names or ()):
        st[0]["twist_rate_prev"] = np.nan
    return st


def motor_inputs(m: MotorInputs) -> MotorInputs:
    """The inputs with every field a float (one compiled signature)."""
    return MotorInputs(float(m.x), float(m.x_d), float(m.x_d_rate), float(m.t), float(m.t_c),
                       float(m.w_w), float(m.t_load), bool(m.locked))


class Surface:
    """Eq. 12 on a law's record: ``m0`` and ``s(x, x_d, t)``, ``lagrange(t)``,
    ``target_rate(x_d_rate, t)``."""

    def __init__(self, params: SurfaceParams, st: np.ndarray) -> None:
        self.params, self._rec, self._st = params, params_record(params), st

    @property
    def m0(self) -> float:
        return float(self._st[0]["m0"])

    def lagrange(self, t: float) -> float:
        return lagrange(self._rec[0], self.m0, float(t))

    def s(self, x: float, x_d: float, t: float) -> float:
        return surface_s(self._rec[0], self.m0, float(x), float(x_d), float(t))

    def target_rate(self, x_d_rate: float, t: float) -> float:
        return target_rate(self._rec[0], self.m0, float(x_d_rate), float(t))


class MotorLaw:
    """What SMC and GP-SMC share in Python: the state record (the ECU's own, or one of its
    own), the surface, what is in flight, ``.s`` and ``.terms`` of the last step."""

    TERMS: tuple[str, ...] = TERMS

    def __init__(self, params: Any, surface: SurfaceParams, dtype: np.dtype[Any],
                 st: np.ndarray | None) -> None:
        self.params, self.pr = params, params_record(params)
        self.st = fresh(dtype) if st is None else st
        self.surface = Surface(surface, self.st)

    @property
    def flight(self) -> RecordView:
        return RecordView(self.st[0]["flight"], flight.OPTIONAL)

    @property
    def s(self) -> float:
        return float(self.st[0]["s"])

    @property
    def terms(self) -> dict[str, float]:
        """The last step's terms by name (empty before the first step)."""
        rec = self.st[0]
        if not rec["stepped"]:
            return {}
        return {name: float(v) for name, v in zip(self.TERMS, rec["terms"], strict=True)}


class SlidingModeController(MotorLaw):
    """``step(inputs, dt) -> T_m`` (Eq. 13, rigid wheel side) with ``.s`` and ``.terms``."""

    def __init__(self, params: SmcParams, st: np.ndarray | None = None) -> None:
        super().__init__(params, params.surface, STATE, st)

    def reset(self, x0: float, x_d0: float, t_m_now: float = 0.0) -> None:
        """A new slip phase: M0 from the speeds it starts with."""
        _reset(self.st, self.pr, float(x0), float(x_d0), float(t_m_now))

    def step(self, m: MotorInputs, dt: float) -> float:
        return _step(self.st, self.pr, motor_inputs(m), float(dt))
