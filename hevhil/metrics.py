"""The seed's comparison figures (Eq. 25-26) from a recorded trace.

- friction loss W_f: the integral of T_c * (w_e - w_m) over the slip phase [kJ];
- max jerk: the largest |da/dt| in the transition window [m/s^3]. The vehicle
  acceleration is low-passed (2nd-order Butterworth, 10 Hz, run forward and
  backward so it adds no lag) before a central difference: 10 Hz keeps the
  driveline's torsional modes (2-3 Hz) and the clutch lock-up shock that the
  occupants feel, and removes the engine's firing ripple (tens of Hz) and the
  sample-to-sample quantisation noise that a raw derivative would amplify;
- max velocity error: the largest |v - v_target| / v_target in the window [%].

The jerk and the velocity error are taken over the transition window: from the
start of the slip to two seconds after the clutch locks, which holds the slip,
the lock-up shock and the driveline's ringing after it (the seed's Figures
10-13 show the same span). Before the slip all three cases run the same code.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

SLIPPING = 1
LOCKED = 2
JERK_CUTOFF_HZ = 10.0
WINDOW_AFTER_S = 2.0
COMFORT_LIMITS = {"germany": 10.0, "china": 17.64}  # m/s^3, quoted by the seed


def butterworth2(dt: float, cutoff_hz: float) -> tuple[tuple[float, float, float],
                                                       tuple[float, float]]:
    """(b0, b1, b2), (a1, a2) of a 2nd-order Butterworth low-pass (bilinear transform).

    Written out (one biquad) rather than pulling in SciPy for a single filter; the live
    dashboard runs the same biquad forward only, sample by sample.
    """
    k = math.tan(math.pi * cutoff_hz * dt)
    q = 1.0 / math.sqrt(2.0)
    norm = 1.0 / (1.0 + k / q + k * k)
    b0 = k * k * norm
    return (b0, 2.0 * b0, b0), (2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm)


def lowpass_zero_phase(x: np.ndarray, dt: float, cutoff_hz: float) -> np.ndarray:
    """2nd-order Butterworth low-pass applied forward and backward (no lag); tests compare
    its gain with the analytic response."""
    b, a = butterworth2(dt, cutoff_hz)
    forward = _biquad(np.asarray(x, dtype=float), b, a)
    return _biquad(forward[::-1], b, a)[::-1]


def _biquad(x: np.ndarray, b: tuple, a: tuple) -> np.ndarray:
    y = np.empty_like(x)
    if x.size == 0:
        return y
    # start at rest on the first sample so the filter adds no start-up transient
    x1 = x2 = x[0]
    y1 = y2 = x[0]
    b0, b1, b2 = b
    a1, a2 = a
    for i, xi in enumerate(x.tolist()):
        yi = b0 * xi + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
        x2, x1, y2, y1 = x1, xi, y1, yi
        y[i] = yi
    return y


def jerk(t: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Vehicle jerk [m/s^3] from acceleration samples on a uniform time grid."""
    dt = float(np.median(np.diff(t)))
    return np.gradient(lowpass_zero_phase(accel, dt, JERK_CUTOFF_HZ), dt)


def slip_phase(t: np.ndarray, clutch_state: np.ndarray) -> tuple[float, float]:
    """Start of the first slip and the first lock after it [s] (nan if absent)."""
    slipping = np.flatnonzero(clutch_state == SLIPPING)
    if slipping.size == 0:
        return math.nan, math.nan
    start = slipping[0]
    locked = np.flatnonzero(clutch_state[start:] == LOCKED)
    end = start + locked[0] if locked.size else len(t) - 1
    return float(t[start]), float(t[end])


def compute(trace: Mapping[str, Sequence[float]]) -> dict:
    """Metrics of one run from its trace.

    The trace holds equal-length columns: t [s], w_e, w_m [rad/s], v, v_target
    [m/s], a [m/s^2], T_c [Nm], clutch_state (0/1/2).
    """
    t = np.asarray(trace["t"], dtype=float)
    state = np.asarray(trace["clutch_state"]).astype(int)
    slip_start, slip_end = slip_phase(t, state)
    in_slip = state == SLIPPING
    slip_power = np.asarray(trace["T_c"]) * (np.asarray(trace["w_e"]) - np.asarray(trace["w_m"]))
    friction_loss = float(np.trapezoid(np.where(in_slip, slip_power, 0.0), t))
    window = _window(t, slip_start, slip_end)
    j = jerk(t, np.asarray(trace["a"], dtype=float))
    v = np.asarray(trace["v"], dtype=float)
    v_target = np.asarray(trace["v_target"], dtype=float)
    moving = window & (v_target > 0.5)
    v_err = np.abs(v - v_target)[moving] / v_target[moving] if moving.any() else np.zeros(1)
    max_jerk = float(np.max(np.abs(j[window]))) if window.any() else math.nan
    slipped = not math.isnan(slip_start)  # a run that ends before the slip has no figures
    return {
        "friction_loss_kj": abs(friction_loss) / 1000.0 if slipped else math.nan,
        "max_jerk": max_jerk,
        "max_velocity_error_pct": float(np.max(v_err) * 100.0) if slipped else math.nan,
        "slip_start_s": slip_start,
        "slip_end_s": slip_end,
        "slip_duration_s": slip_end - slip_start,
        "max_jerk_whole_run": float(np.max(np.abs(j[t > t[0] + 0.1]))) if t.size > 200 else 0.0,
        "within_comfort": {name: bool(max_jerk <= limit) if slipped else None
                           for name, limit in COMFORT_LIMITS.items()},
    }


def _window(t: np.ndarray, slip_start: float, slip_end: float) -> np.ndarray:
    if math.isnan(slip_start):
        return np.zeros_like(t, dtype=bool)
    return (t >= slip_start) & (t <= slip_end + WINDOW_AFTER_S)
