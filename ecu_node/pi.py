"""A PI controller in the simple-pid mould: pure, clock-free, clamped, terms exposed.

Gains may change between calls (the fuzzy tuner does that); the integral is the plain
integral of the error from 0 to t (the paper's Eq. 20 prints its limits as "from t to 0"), so
a gain change rescales the integral term rather than being absorbed into a stored state.

`pi_step` is the law, a compiled kernel on plain numbers (the driver, the idle governor and the
fuzzy PI call it with their own integral); `PI` keeps one integral for a caller in Python.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hevhil.compiled import jit

TERMS = ("p", "i", "ff", "saturated")


@jit
def pi_step(kp: float, ki: float, u_min: float, u_max: float, integral_limit: float,
            integral: float, error: float, dt: float, ff: float
            ) -> tuple[float, float, float, float, float]:
    """``u = ff + kp e + ki * integral(e)``, clamped to ``[u_min, u_max]``:
    (u, the new integral, and the terms p, i, saturated).

    Anti-windup by clamping: the integral is frozen while the output is saturated in the
    direction the error would push it further, and bounded to ``+-integral_limit``.
    """
    candidate = min(max(integral + error * dt, -integral_limit), integral_limit)
    u_raw = ff + kp * error + ki * candidate
    u = min(max(u_raw, u_min), u_max)
    pushing_out = (u_raw > u_max and error > 0) or (u_raw < u_min and error < 0)
    if not pushing_out:
        integral = candidate
    # p reacts to the present error; i removes the steady offset the feedforward misses
    return u, integral, kp * error, ki * integral, 1.0 if u != u_raw else 0.0


@dataclass
class PI:
    """``u = ff + kp e + ki * integral(e)``, clamped to ``[u_min, u_max]`` (see `pi_step`)."""

    kp: float
    ki: float
    u_min: float
    u_max: float
    integral_limit: float = float("inf")
    integral: float = 0.0
    terms: dict[str, float] = field(default_factory=dict)

    def step(self, error: float, dt: float, ff: float = 0.0) -> float:
        """One control step; ``ff`` is a feedforward added before the clamp (what the model
        says is needed, so the loop only corrects)."""
        u, self.integral, p, i, saturated = pi_step(
            float(self.kp), float(self.ki), float(self.u_min), float(self.u_max),
            float(self.integral_limit), float(self.integral), float(error), float(dt),
            float(ff))
        self.terms = {"p": p, "i": i, "ff": ff, "saturated": saturated}
        return u

    def reset(self, integral: float = 0.0) -> None:
        """Bumpless restart: preset the integral (e.g. to carry over a previous output)."""
        self.integral = integral
