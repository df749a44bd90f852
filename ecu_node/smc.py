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
  merges into the drive cycle's.
* "d is the disturbance, and it contains the modeling error and parameter perturbation": the
  paper gives no estimator, so ``d = 0`` and the switching term carries what the model misses.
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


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


@dataclass(frozen=True)
class MotorInputs:
    """What the motor law sees at one control step (SI; torques in Nm)."""

    x: float  # rad/s, motor speed (measured)
    x_d: float  # rad/s, ideal trajectory (Eq. 11)
    x_d_rate: float  # rad/s^2, its derivative
    t: float  # s, since the slip began
    t_c: float  # Nm, clutch torque on the driven plate (DBC sign); T_i once locked
    w_w: float  # rad/s, wheel speed (measured)
    t_load: float  # Nm, road load at the wheels (Eq. 2 without delta m dv/dt)
    locked: bool = False  # the lock blend: the engine turns with the motor


def torque_limit(t_max: float, p_max: float, w: float) -> float:
    """Available torque magnitude at speed ``w``: the torque limit or the power limit."""
    return min(t_max, p_max / max(abs(w), 1e-3))


def theta(s: float, sigma: float) -> float:
    """Eq. 14: the continuous stand-in for sgn(s)."""
    return s / (abs(s) + sigma)


@dataclass
class Surface:
    """Eq. 12 with ``M0 = k (x(0) - x_d(0))``: ``S(0) = 0``, no reaching phase."""

    params: SurfaceParams
    m0: float = 0.0

    def reset(self, x0: float, x_d0: float) -> None:
        self.m0 = self.params.k * (x0 - x_d0)

    def lagrange(self, t: float) -> float:
        """``L(x, t) = M0 exp(-alpha t)`` (Eq. 8)."""
        return self.m0 * math.exp(-self.params.alpha * t)

    def s(self, x: float, x_d: float, t: float) -> float:
        return self.params.k * (x - x_d) - self.lagrange(t)

    def target_rate(self, x_d_rate: float, t: float) -> float:
        """``x*'``: the motor acceleration that keeps ``dS/dt = 0``."""
        p = self.params
        return x_d_rate - self.lagrange(t) * p.alpha / p.k


def sliding_law(p: SmcParams, surface: Surface, m: MotorInputs,
                wheel_side: float) -> tuple[float, dict[str, float]]:
    """Eq. 13 at the state and time of ``m`` with the wheel-side torque [Nm at the wheels].

    ``wheel_side`` is Eq. 13's bracket ``J_w w_w' + b_w w_w + T_L`` (SMC) or, for GP-SMC, the
    shaft torque ``k_s theta_s + b_s (x / (i_0 i_g) - w_w)`` of Eq. 16. Returns the unclamped
    torque and its terms.
    """
    sp = surface.params
    j = p.j_m + (p.j_e if m.locked else 0.0)
    s = surface.s(m.x, m.x_d, m.t)
    terms = {
        "J_m x_d'": j * m.x_d_rate,  # follow the drive cycle's acceleration
        "-(J_m/k) M0 alpha exp(-alpha t)": -j / sp.k * surface.lagrange(m.t) * sp.alpha,
        "b_m x": p.b_m * m.x,  # the motor's own friction
        "-T_c": -m.t_c,  # cancel the clutch torque on the driven plate
        "-d": 0.0,  # no disturbance estimate (see the module docstring)
        "wheel side": wheel_side / p.ratio,  # what the driveline beyond the motor takes
        "-chi theta(s)": -sp.chi * theta(s, sp.sigma),  # hold S = 0 despite model error
    }
    return math.fsum(terms.values()), {**terms, "s": s}


@dataclass
class SlidingModeController:
    """``step(inputs) -> T_m`` (Eq. 13, rigid wheel side) with ``.s`` and ``.terms``."""

    params: SmcParams
    surface: Surface = field(init=False)
    s: float = 0.0
    terms: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.surface = Surface(self.params.surface)

    def reset(self, x0: float, x_d0: float) -> None:
        """A new slip phase: M0 from the speeds it starts with."""
        self.surface.reset(x0, x_d0)
        self.s = 0.0

    def wheel_side(self, m: MotorInputs) -> float:
        """Eq. 13's bracket ``J_w w_w' + b_w w_w + T_L`` with ``w_w'`` on the surface."""
        p = self.params
        w_w_rate = self.surface.target_rate(m.x_d_rate, m.t) / p.ratio
        return p.j_w * w_w_rate + p.b_w * m.w_w + m.t_load

    def step(self, m: MotorInputs) -> float:
        p = self.params
        u_raw, terms = sliding_law(p, self.surface, m, self.wheel_side(m))
        limit = torque_limit(p.t_max, p.p_max, m.x)
        u = min(max(u_raw, -limit), limit)
        self.s = terms["s"]
        self.terms = {**terms, "saturated": float(u != u_raw)}
        return u
