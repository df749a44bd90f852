"""Single dry clutch: its states (the DBC's ClutchState table) and the lock-up merge.

The friction law and capacity are in driveline.py (hot loop); the switching
logic (which state, when) is in stepper.py.
"""

from __future__ import annotations

from typing import Any

from hevhil.compiled import jit
from hevhil.protocol.tables import ClutchState

__all__ = ["ClutchState", "merge_speeds"]  # the states are the DBC's table (checked at load)


@jit
def merge_speeds(w_e: float, w_m: float, p: Any) -> tuple[float, float]:
    """Common speed conserving J_e w_e + J_m w_m, and the kinetic energy the merge dissipates.

    Lock-up is located where the slip crosses zero, so the loss is tiny; it is
    still booked as clutch loss so the energy balance stays exact.
    """
    j = p.j_e + p.j_m
    w = (p.j_e * w_e + p.j_m * w_m) / j
    loss = 0.5 * p.j_e * p.j_m / j * (w_e - w_m) ** 2
    return w, loss
