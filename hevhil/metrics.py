"""The paper's comparison figures (its Eq. 25-26, Table 5) and observables, from a trace.

The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317.

The engagement runs from ``t1``, the first sample the clutch slips (first contact), to ``t2``,
the first lock that holds for ``LOCK_HOLD_S`` (plates that touch and break away at once have not
ended the slip). Eq. 26 names ``t1`` and ``t2`` "initial time and end time of the clutch
slipping process"; a slip after ``t2`` (a re-slip after the lock) is not part of it.

- friction loss W_f (Eq. 26): the integral of ``T_c (w_e - w_m)`` from ``t1`` to ``t2`` [kJ];
- max jerk (Eq. 25): the largest ``|da/dt|`` from ``t1`` to ``t2 + SETTLE_S`` [m/s^3]. The
  vehicle acceleration is low-passed (2nd-order Butterworth, 10 Hz, run forward and backward so
  it adds no lag) before a central difference: 10 Hz keeps the driveline's torsional modes
  (1-3 Hz) and the lock-up shock that the occupants feel, and removes the engine's firing ripple
  (tens of Hz) and the sample-to-sample quantisation noise a raw derivative would amplify;
- max velocity error: the largest ``|v - v_target| / v_target`` over the same window [%].

``SETTLE_S`` (0.5 s) is our choice. The paper takes its jerk "during the clutch slipping
process"; the window adds what the lock itself sets off: the lock-up shock's first swing at the
locked driveline's first torsional mode (1.4 Hz, a half period of 0.36 s) and the ECU's hand-over
to the EMS (0.05 s lock confirmation, 0.3 s blend). What comes after is hybrid driving on the
driver model and the EMS, the same code in every case. The observables the paper reports in
Section 4, measured the same way in every case:

- ``slip_duration_s``: ``t2 - t1`` (the paper, case I: 13.62 s to 15.69 s);
- ``driven_plate_dip_rpm``: how far the driven-plate (motor) speed falls below its trend at the
  slip start ("the driven plate speed was immediately reduced by about 89 r/min"): the largest
  ``trend - w_m`` within ``DIP_WINDOW_S`` (0.25 s) of ``t1`` (and before ``t2``), the trend being
  the straight line fitted to ``w_m`` over the ``TREND_S`` (0.2 s) before ``t1``. 0.25 s is about
  the first half period of the open driveline's first torsional mode (2.3 Hz), where a clutch
  torque step puts the deepest dip;
- ``clutch_torque_at_slip_start_nm``: the clutch torque at the bottom of that dip ("At this
  moment, the torque transmitted by the clutch ... (-98.7 Nm)"), in the DBC's sign: positive
  from engine to driven plate, so a clutch that drags the driven plate back is negative;
- ``motor_torque_after_lock_nm``: the mean motor torque over the 0.5 s before ``t2 +
  MOTOR_AFTER_S`` (3 s), once the EMS has taken the engine up ("With the gradual increase in
  engine torque, the motor torque decreased to 100 Nm").
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

SLIPPING = 1
LOCKED = 2
JERK_CUTOFF_HZ = 10.0
SETTLE_S = 0.5
MOTOR_AFTER_S = 3.0
LOCK_HOLD_S = 0.1
DIP_WINDOW_S = 0.25
TREND_S = 0.2
MOTOR_MEAN_S = 0.5
RPM_PER_RAD_S = 30.0 / math.pi
COMFORT_LIMITS = {"germany": 10.0, "china": 17.64}  # m/s^3, quoted by the paper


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
    """``(t1, t2)``: the first slipping sample, and the start of the first lock after it that
    holds for ``LOCK_HOLD_S`` (the run's end if none does); nan if the clutch never slips."""
    slipping = np.flatnonzero(clutch_state == SLIPPING)
    if slipping.size == 0:
        return math.nan, math.nan
    start = int(slipping[0])
    locked = clutch_state[start:] == LOCKED
    # starts and ends of the LOCKED runs after t1
    edges = np.diff(np.concatenate(([0], locked.astype(np.int8), [0])))
    for begin, end in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        last = start + end - 1
        if last == len(t) - 1 or t[last] - t[start + begin] >= LOCK_HOLD_S:
            return float(t[start]), float(t[start + begin])
    return float(t[start]), float(t[-1])


def compute(trace: Mapping[str, Sequence[float]]) -> dict:
    """Metrics and observables of one run from its trace.

    The trace holds equal-length columns: t [s], w_e, w_m [rad/s], v, v_target [m/s],
    a [m/s^2], T_c [Nm], clutch_state (0/1/2), and T_m or MotorTorqueReq [Nm].
    """
    t = np.asarray(trace["t"], dtype=float)
    state = np.asarray(trace["clutch_state"]).astype(int)
    t1, t2 = slip_phase(t, state)
    if math.isnan(t1):  # a run that ends before the slip has no figures
        return _no_slip(t, np.asarray(trace["a"], dtype=float))
    w_e, w_m = np.asarray(trace["w_e"], dtype=float), np.asarray(trace["w_m"], dtype=float)
    t_c = np.asarray(trace["T_c"], dtype=float)
    engaged = (t >= t1) & (t <= t2)
    friction_loss = float(np.trapezoid((t_c * (w_e - w_m))[engaged], t[engaged]))
    window = (t >= t1) & (t <= t2 + SETTLE_S)
    j = jerk(t, np.asarray(trace["a"], dtype=float))
    v = np.asarray(trace["v"], dtype=float)
    v_target = np.asarray(trace["v_target"], dtype=float)
    moving = window & (v_target > 0.5)
    v_err = np.abs(v - v_target)[moving] / v_target[moving] if moving.any() else np.zeros(1)
    max_jerk = float(np.max(np.abs(j[window])))
    return {
        "friction_loss_kj": friction_loss / 1000.0,
        "max_jerk": max_jerk,
        "max_velocity_error_pct": float(np.max(v_err) * 100.0),
        "slip_start_s": t1,
        "slip_end_s": t2,
        "slip_duration_s": t2 - t1,
        **_dip(t, w_m, t_c, t1, t2),
        "motor_torque_after_lock_nm": _motor_after_lock(trace, t, t2),
        "max_jerk_whole_run": float(np.max(np.abs(j[t > t[0] + 0.1]))) if t.size > 200 else 0.0,
        "within_comfort": {name: bool(max_jerk <= limit)
                           for name, limit in COMFORT_LIMITS.items()},
    }


def below_trend(t: np.ndarray, w_m: np.ndarray, t1: float) -> np.ndarray | None:
    """How far ``w_m`` lies below the straight line fitted over the ``TREND_S`` before ``t1``
    [rad/s, positive = below]; None if the trace has no such stretch."""
    before = (t >= t1 - TREND_S) & (t < t1)
    if before.sum() < 2:
        return None
    slope, offset = np.polyfit(t[before] - t1, w_m[before], 1)
    return slope * (t - t1) + offset - w_m


def _dip(t: np.ndarray, w_m: np.ndarray, t_c: np.ndarray, t1: float,
         t2: float) -> dict[str, float]:
    """The driven-plate dip at the slip start and the clutch torque at its bottom."""
    after = (t >= t1) & (t <= min(t1 + DIP_WINDOW_S, t2))
    below = below_trend(t, w_m, t1)
    if below is None or not after.any():
        return {"driven_plate_dip_rpm": math.nan, "clutch_torque_at_slip_start_nm": math.nan}
    drop = below[after]
    bottom = int(np.argmax(drop))
    return {"driven_plate_dip_rpm": float(drop[bottom]) * RPM_PER_RAD_S,
            "clutch_torque_at_slip_start_nm": float(t_c[after][bottom])}


def _motor_after_lock(trace: Mapping[str, Sequence[float]], t: np.ndarray, t2: float) -> float:
    motor = trace["T_m"] if "T_m" in trace else trace.get("MotorTorqueReq")
    end = t2 + MOTOR_AFTER_S
    span = (t > end - MOTOR_MEAN_S) & (t <= end)
    if motor is None or not span.any() or t[-1] < end - 1e-9:
        return math.nan
    return float(np.mean(np.asarray(motor, dtype=float)[span]))


def _no_slip(t: np.ndarray, accel: np.ndarray) -> dict:
    nan = math.nan
    whole = jerk(t, accel) if t.size > 200 else np.zeros(1)
    return {"friction_loss_kj": nan, "max_jerk": nan, "max_velocity_error_pct": nan,
            "slip_start_s": nan, "slip_end_s": nan, "slip_duration_s": nan,
            "driven_plate_dip_rpm": nan, "clutch_torque_at_slip_start_nm": nan,
            "motor_torque_after_lock_nm": nan,
            "max_jerk_whole_run": float(np.max(np.abs(whole[t > t[0] + 0.1])))
            if t.size > 200 else 0.0,
            "within_comfort": dict.fromkeys(COMFORT_LIMITS)}
