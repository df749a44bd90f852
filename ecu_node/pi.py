"""A PI controller in the simple-pid mould: pure, clock-free, clamped, terms exposed.

Gains may change between calls (the fuzzy tuner does that); the integral is the plain
integral of the error from 0 to t (the paper's Eq. 20 prints its limits as "from t to 0"), so
a gain change rescales the integral term rather than being absorbed into a stored state.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class PI:
    """``u = ff + kp e + ki * integral(e)``, clamped to ``[u_min, u_max]``.

    Anti-windup by clamping: the integral is frozen while the output is saturated in the
    direction the error would push it further, and bounded to ``+-integral_limit``.
    """

    kp: float
    ki: float
    u_min: float
    u_max: float
    integral_limit: float = float("inf")
    integral: float = 0.0
    terms: dict[str, float] = field(default_factory=dict)

    def step(self, error: float, dt: float, ff: float = 0.0) -> float:
        """One control step; ``ff`` is a feedforward added before the clamp."""
        candidate = min(max(self.integral + error * dt, -self.integral_limit), self.integral_limit)
        u_raw = ff + self.kp * error + self.ki * candidate
        u = min(max(u_raw, self.u_min), self.u_max)
        pushing_out = (u_raw > self.u_max and error > 0) or (u_raw < self.u_min and error < 0)
        if not pushing_out:
            self.integral = candidate
        self.terms = {
            "p": self.kp * error,  # reacts to the present error
            "i": self.ki * self.integral,  # removes the steady offset the feedforward misses
            "ff": ff,  # what the model says is needed, so the loop only corrects
            "saturated": float(u != u_raw),
        }
        return u

    def reset(self, integral: float = 0.0) -> None:
        """Bumpless restart: preset the integral (e.g. to carry over a previous output)."""
        self.integral = integral
