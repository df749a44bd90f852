"""The paper's comparison figures (its Eq. 25-26, Table 5) and observables, from a trace.

The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317.

The slip runs from ``t1``, the first sample the clutch slips (first contact), to ``t2``, the
lock: the first sample of the first LOCKED run that holds for ``LOCK_HOLD_S`` (plates that touch
and break away at once have not ended the slip). The paper: "When the driving plate rotates
synchronously with the driven plate, the vehicle enters into the hybrid driving mode", and Eq.
26's ``t1`` and ``t2`` are the "initial time and end time of the clutch slipping process"; a
slip after ``t2`` (a re-slip after the lock) is not part of it.

- friction loss W_f (Eq. 26): the integral of ``T_c (w_e - w_m)`` from ``t1`` to ``t2`` [kJ];
- max jerk (Eq. 25): the largest ``|da/dt|`` from ``t1`` to ``t2``, both included [m/s^3]. The
  paper takes "the maximum vehicle jerk during the clutch slipping process", so the window is
  the slip itself with no settling margin. The vehicle acceleration is low-passed (2nd-order
  Butterworth, 10 Hz, run forward and backward so it adds no lag) before a central difference:
  10 Hz keeps the driveline's torsional modes (1-3 Hz) and removes the engine's firing ripple
  (tens of Hz) and the sample-to-sample quantisation noise a raw derivative would amplify. The
  lock instant ``t2`` is the window's last sample; the filter being zero phase, what the lock
  sets off within about 1 / (2 x 10 Hz) = 50 ms of it shows partly there. The lock-up shock's
  full swing does not: the shaft is compliant, so the vehicle feels the lock through the locked
  driveline's first torsional mode (1.4 Hz), whose first jerk peak comes a quarter period
  (about 0.18 s) after the lock, and the ECU hands its motor over to the energy management once
  it has confirmed the lock. Both come after the slipping process; they are reported apart, over
  the ``AFTER_LOCK_S`` (0.5 s) after ``t2`` (``max_jerk_after_lock``);
- max velocity error: the paper gives no formula ("Maximum Vehicle Velocity Error (%)", Table 5;
  Eq. 25's ``v`` is "the vehicle velocity determined by the driving cycle"). Our choice: the
  error the engagement adds, the largest ``|e(t) - e(t1)| / v_target(t)`` from ``t1`` to ``t2``
  with ``e = v - v_target`` (``max_velocity_error_pct``). The error ``e(t1)`` the driver model
  already had when the slip began is the same in every case (they share the code until then);
  the absolute ``|e| / v_target`` over the same window is reported beside it
  (``max_velocity_error_abs_pct``), and the engagement's own error over the 0.5 s after the
  lock too (``max_velocity_error_after_lock_pct``).

The observables the paper reports in Section 4, measured the same way in every case:

- ``slip_duration_s``: ``t2 - t1``. The paper, case I: "the mode transition occurred around
  13.62 s" and "Until 15.69 s later, the clutch was completely engaged and in a locked state":
  its slip lasts at most 2.07 s (the mode transition may begin before the plates touch);
- ``driven_plate_dip_rpm``: how far the driven-plate (motor) speed falls below its trend at the
  slip start ("the driven plate speed was immediately reduced by about 89 r/min"): the largest
  ``trend - w_m`` within ``DIP_WINDOW_S`` (0.25 s) of ``t1`` (and before ``t2``), the trend being
  the straight line fitted to ``w_m`` over the ``TREND_S`` (0.2 s) before ``t1``. 0.25 s is about
  the first half period of the open driveline's first torsional mode (2.3 Hz), where a clutch
  torque step puts the deepest dip;
- ``clutch_torque_at_slip_start_nm``: the clutch torque at the bottom of that dip. The paper:
  "At this moment, the torque transmitted by the clutch is regarded as an interference torque,
  which corresponds to a negative torque (-98.7 Nm) on the output shaft of the engine." Ours is
  in the DBC's sign, the torque the clutch passes from the engine's output shaft to the driven
  plate: negative while the slower engine is dragged up and the driven plate back, the sign
  the paper gives. (Eq. 1 writes ``+T_c`` on the engine, the opposite convention: there the
  same torque is positive.);
- ``motor_torque_after_lock_nm``: the mean motor torque over the 0.5 s before ``t2 +
  MOTOR_AFTER_S`` (3 s), once the EMS has taken the engine up ("With the gradual increase in
  engine torque, the motor torque decreased to 100 Nm"). The EMS's engine share was chosen with
  that figure in view (config/controllers.yaml), so ours is calibrated, not reproduced.

Where the trace carries the ECU's clutch torque (column ``T_c_ecu``, the torque its motor laws
take), its error against the plant's over the samples of the slip where the plant's clutch
slips is reported too (``clutch_torque_error_rms_nm``, ``clutch_torque_error_max_nm``; locked,
the ECU takes its engine model whatever its source, see ecu_node/clutch_torque.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hevhil.protocol.tables import ClutchState

Columns = Mapping[str, np.ndarray]  # a trace's columns by name (`Trace.arrays()`)

SLIPPING, LOCKED = int(ClutchState.SLIPPING), int(ClutchState.LOCKED)  # the trace's clutch_state
JERK_CUTOFF_HZ = 10.0
AFTER_LOCK_S = 0.5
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


def _biquad(x: np.ndarray, b: tuple[float, float, float], a: tuple[float, float]) -> np.ndarray:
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
    rate: np.ndarray = np.gradient(lowpass_zero_phase(accel, dt, JERK_CUTOFF_HZ), dt)
    return rate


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


def no_slip_reason(cases: str, t_end_s: float | None) -> str:
    """Why a run's slip figures read n/a: it ended before the clutch slipped."""
    span = (f"it ends at t={t_end_s:.2f} s" if t_end_s is not None
            else "it ends before the transition")
    return (f"n/a: the clutch never slipped in {cases}'s run ({span}), so there is no slip "
            "phase to measure; a run or log through the mode transition has the figures")


def compute(trace: Columns) -> dict[str, Any]:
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
    slip = (t >= t1) & (t <= t2)
    friction_loss = float(np.trapezoid((t_c * (w_e - w_m))[slip], t[slip]))
    after = (t > t2) & (t <= t2 + AFTER_LOCK_S)
    j = np.abs(jerk(t, np.asarray(trace["a"], dtype=float)))
    max_jerk = float(np.max(j[slip]))
    return {
        "friction_loss_kj": friction_loss / 1000.0,
        "max_jerk": max_jerk,
        **_velocity_errors(trace, t, t1, slip, after),
        "slip_start_s": t1,
        "slip_end_s": t2,
        "slip_duration_s": t2 - t1,
        **_dip(t, w_m, t_c, t1, t2),
        "motor_torque_after_lock_nm": _motor_after_lock(trace, t, t2),
        "max_jerk_after_lock": float(np.max(j[after])) if after.any() else math.nan,
        "max_jerk_whole_run": float(np.max(j[t > t[0] + 0.1])) if t.size > 200 else 0.0,
        **_clutch_torque_error(trace, t_c, slip & (state == SLIPPING)),
        "within_comfort": {name: bool(max_jerk <= limit)
                           for name, limit in COMFORT_LIMITS.items()},
    }


def _velocity_errors(trace: Columns, t: np.ndarray, t1: float,
                     slip: np.ndarray, after: np.ndarray) -> dict[str, float]:
    """The engagement's own velocity error over the slip and after it, and the absolute one
    over the slip [% of the target speed]."""
    v = np.asarray(trace["v"], dtype=float)
    v_target = np.asarray(trace["v_target"], dtype=float)
    error = v - v_target
    own = np.abs(error - error[int(np.searchsorted(t, t1))])
    moving = v_target > 0.5

    def largest(values: np.ndarray, window: np.ndarray) -> float:
        w = window & moving
        return float(np.max(values[w] / v_target[w]) * 100.0) if w.any() else math.nan

    return {"max_velocity_error_pct": largest(own, slip),
            "max_velocity_error_abs_pct": largest(np.abs(error), slip),
            "max_velocity_error_after_lock_pct": largest(own, after)}


def _clutch_torque_error(trace: Columns, t_c: np.ndarray,
                         slip: np.ndarray) -> dict[str, float]:
    """The ECU's clutch torque against the plant's where the trace has it, over ``slip``."""
    if "T_c_ecu" not in trace or not slip.any():
        return {}
    error = (np.asarray(trace["T_c_ecu"], dtype=float) - t_c)[slip]
    return {"clutch_torque_error_rms_nm": float(np.sqrt(np.mean(error**2))),
            "clutch_torque_error_max_nm": float(np.max(np.abs(error)))}


def below_trend(t: np.ndarray, w_m: np.ndarray, t1: float) -> np.ndarray | None:
    """How far ``w_m`` lies below the straight line fitted over the ``TREND_S`` before ``t1``
    [rad/s, positive = below]; None if the trace has no such stretch."""
    before = (t >= t1 - TREND_S) & (t < t1)
    if before.sum() < 2:
        return None
    slope, offset = np.polyfit(t[before] - t1, w_m[before], 1)
    below: np.ndarray = slope * (t - t1) + offset - w_m
    return below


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


def _motor_after_lock(trace: Columns, t: np.ndarray, t2: float) -> float:
    motor = trace["T_m"] if "T_m" in trace else trace.get("MotorTorqueReq")
    end = t2 + MOTOR_AFTER_S
    span = (t > end - MOTOR_MEAN_S) & (t <= end)
    if motor is None or not span.any() or t[-1] < end - 1e-9:
        return math.nan
    return float(np.mean(np.asarray(motor, dtype=float)[span]))


def _no_slip(t: np.ndarray, accel: np.ndarray) -> dict[str, Any]:
    nan = math.nan
    whole = jerk(t, accel) if t.size > 200 else np.zeros(1)
    return {"friction_loss_kj": nan, "max_jerk": nan, "max_velocity_error_pct": nan,
            "max_velocity_error_abs_pct": nan, "max_velocity_error_after_lock_pct": nan,
            "slip_start_s": nan, "slip_end_s": nan, "slip_duration_s": nan,
            "driven_plate_dip_rpm": nan, "clutch_torque_at_slip_start_nm": nan,
            "motor_torque_after_lock_nm": nan, "max_jerk_after_lock": nan,
            "max_jerk_whole_run": float(np.max(np.abs(whole[t > t[0] + 0.1])))
            if t.size > 200 else 0.0,
            "within_comfort": dict.fromkeys(COMFORT_LIMITS)}
