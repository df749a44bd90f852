"""Active damping on a two-inertia test driveline (motor | soft shaft | vehicle)."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from ecu_node.anti_jerk import ActiveDamper
from hevhil.protocol.dbc import load_dbc

J_M, J_V, K_S = 0.8, 31.4, 164.0  # motor, vehicle at the motor shaft, shaft stiffness there
DT = load_dbc().control_period_ns / 1e9  # the damper runs every control step


def ring(gain: float, seconds: float = 4.0) -> np.ndarray:
    """Shaft torque after a 200 Nm motor torque step."""
    damper = ActiveDamper(gain=gain, filter_time=0.005)
    w_m = w_v = twist = 0.0
    out = []
    for _ in range(round(seconds / DT)):
        t_m = 200.0 + damper.step(w_m, w_v, DT)
        for _ in range(4):
            h = DT / 4
            t_s = K_S * twist
            w_m += h * (t_m - t_s) / J_M
            w_v += h * t_s / J_V
            twist += h * (w_m - w_v)
        out.append(K_S * twist)
    return np.array(out)


def test_damper_kills_the_ringing_and_keeps_the_mean_torque() -> None:
    free, damped = ring(0.0), ring(15.0)
    steady = 200.0 * J_V / (J_M + J_V)  # the shaft carries the vehicle's share of the torque
    late = slice(round(1.0 / DT), None)
    assert np.ptp(free[late]) > 100.0  # undamped: still ringing after a second
    assert np.ptp(damped[late]) < 0.02 * np.ptp(free[late])
    assert_allclose(damped[-1], steady, rtol=1e-3)
    assert np.max(damped) < np.max(free)  # smaller first overshoot too


def test_no_correction_without_twist() -> None:
    damper = ActiveDamper(gain=15.0, filter_time=0.005)
    assert damper.step(120.0, 120.0, DT) == 0.0
