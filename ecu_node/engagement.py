"""The clutch's clamp-force schedule: one fixed ramp from the kiss point, the same in every case.

The paper's Table 4 names no clutch control; its cases differ in how the motor and the engine
are driven, so the clutch force is a pure function of the time since the slip began. The two
functions are compiled kernels on the schedule's record (or the dataclass's fields).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hevhil.compiled import jit


@dataclass(frozen=True)
class ClutchSchedule:
    kiss_force: float  # N, lining contact (end of the fill)
    ramp_rate: float  # N/s, fixed ramp during the slip
    lock_rate: float  # N/s, ramp to the full clamp once locked
    max_force: float  # N, full clamp


@jit
def ramp_force(s: Any, t_slip: float) -> float:
    """Fixed ramp from the kiss point, ``t_slip`` seconds into the slip [N]."""
    return min(s.kiss_force + s.ramp_rate * max(t_slip, 0.0), s.max_force)


@jit
def toward_full_clamp(s: Any, force: float, dt: float) -> float:
    """One step of the lock ramp from ``force`` to the full clamp [N]."""
    return min(force + s.lock_rate * dt, s.max_force)
