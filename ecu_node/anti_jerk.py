"""Active driveline damping (anti-jerk): motor torque against the shaft's twist rate.

The drive shaft is soft (first torsional mode 1.4-2.3 Hz, damping ratio ~0.1), so any torque
step rings for seconds and the rigid model the control laws use stops being true. A
production ECU therefore adds, after every torque source, a damping torque on the twist
rate ``w_m - i_g i_0 w_w`` (motor speed minus wheel speed referred to the motor), which is
zero in steady state and so changes no operating point. The twist rate is low-pass filtered
against the quantisation of the two speed signals.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hevhil.compiled import fields, jit, record

STATE = np.dtype(fields("twist_rate", "correction"))  # rad/s filtered; Nm, the last output


@jit
def damper_step(s: Any, gain: float, filter_time: float, w_m: float, w_wheel_at_motor: float,
                dt: float) -> float:
    """The correction [Nm]: the twist rate low-passed, opposed like a damper."""
    alpha = dt / (filter_time + dt)
    s.twist_rate += alpha * ((w_m - w_wheel_at_motor) - s.twist_rate)
    s.correction = -gain * s.twist_rate  # oppose the twisting, like a damper
    return s.correction


@jit
def _step(st: np.ndarray, gain: float, filter_time: float, w_m: float, w_wheel: float,
          dt: float) -> float:
    return damper_step(st[0], gain, filter_time, w_m, w_wheel, dt)


class ActiveDamper:
    """``step(w_m, w_wheel_at_motor, dt) -> correction [Nm]``; ``.twist_rate`` for telemetry;
    ``st`` the state record (the ECU's own, when it is the ECU's)."""

    def __init__(self, gain: float, filter_time: float, st: np.ndarray | None = None) -> None:
        self.gain, self.filter_time = gain, filter_time  # Nm s/rad; s, on the twist rate
        self.st = record(STATE) if st is None else st

    @property
    def twist_rate(self) -> float:
        return float(self.st[0]["twist_rate"])

    @property
    def correction(self) -> float:
        return float(self.st[0]["correction"])

    def step(self, w_m: float, w_wheel_at_motor: float, dt: float) -> float:
        return _step(self.st, float(self.gain), float(self.filter_time), float(w_m),
                     float(w_wheel_at_motor), float(dt))
