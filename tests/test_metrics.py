"""The comparison metrics on traces whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from hevhil.runtime import metrics

DT = 0.001


def tone(freq_hz: float, seconds: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, seconds, DT)
    return t, np.sin(2 * math.pi * freq_hz * t)


@pytest.mark.parametrize("freq_hz", [1.0, 2.5, 10.0, 40.0])
def test_zero_phase_lowpass_has_the_butterworth_gain_squared(freq_hz: float) -> None:
    t, x = tone(freq_hz)
    y = metrics.lowpass_zero_phase(x, DT, 10.0)
    middle = slice(len(t) // 4, 3 * len(t) // 4)  # away from the ends
    gain = np.max(np.abs(y[middle]))
    # Forward-backward squares the order-2 magnitude: 1 / (1 + (f/fc)^4), with the
    # bilinear transform's frequency warping f -> tan(pi f dt).
    ratio = math.tan(math.pi * freq_hz * DT) / math.tan(math.pi * 10.0 * DT)
    assert_allclose(gain, 1.0 / (1.0 + ratio**4), rtol=0.005)
    # zero phase: the output is the input scaled, not shifted
    assert_allclose(y[middle], gain * x[middle], atol=0.01)


def test_jerk_of_a_slow_sine_is_its_derivative() -> None:
    t, a = tone(1.0)
    j = metrics.jerk(t, 2.0 * a)
    middle = slice(500, -500)
    expected = 2.0 * 2 * math.pi * np.cos(2 * math.pi * t)
    assert_allclose(j[middle], expected[middle], atol=0.02 * 4 * math.pi)


def synthetic_trace(seconds: float = 5.0) -> dict[str, np.ndarray]:
    """1 s of slip at 200 Nm and 30 rad/s slip speed, then lock."""
    t = np.arange(0.0, seconds, DT)
    state = np.where(t < 1.0, 0, np.where(t < 2.0, 1, 2))
    w_m = np.full_like(t, 120.0)
    w_e = np.where(state == 1, 90.0, np.where(state == 2, 120.0, 0.0))
    v = np.full_like(t, 5.5)
    return {"t": t, "clutch_state": state, "T_c": np.where(state == 1, -200.0, 0.0),
            "w_e": w_e, "w_m": w_m, "v": v, "v_target": np.full_like(t, 5.0),
            "a": np.zeros_like(t), "MotorTorqueReq": np.full_like(t, 100.0)}


def test_friction_loss_and_slip_times() -> None:
    result = metrics.compute(synthetic_trace())
    assert_allclose(result["friction_loss_kj"], 200 * 30 * 1.0 / 1000, rtol=2e-3)  # Eq. 26
    assert result["slip_start_s"] == pytest.approx(1.0, abs=DT)
    assert result["slip_end_s"] == pytest.approx(2.0, abs=DT)
    assert result["max_velocity_error_abs_pct"] == pytest.approx(10.0)
    assert result["max_velocity_error_pct"] == 0.0  # the error it had at t1 is not the slip's
    assert result["max_jerk"] == pytest.approx(0.0, abs=1e-9)
    assert result["within_comfort"] == {"germany": True, "china": True}


def test_a_run_without_a_slip_has_no_figures_rather_than_zeros() -> None:
    trace = synthetic_trace()
    trace["clutch_state"] = np.zeros_like(trace["t"], dtype=int)
    result = metrics.compute(trace)
    for key in ("slip_start_s", "friction_loss_kj", "max_jerk", "max_velocity_error_pct",
                "max_velocity_error_abs_pct", "max_jerk_after_lock", "driven_plate_dip_rpm",
                "clutch_torque_at_slip_start_nm", "motor_torque_after_lock_nm"):
        assert math.isnan(result[key]), key
    assert result["within_comfort"] == {"germany": None, "china": None}


def test_friction_loss_stops_at_the_lock_a_re_slip_after_it_is_not_the_engagement() -> None:
    """Eq. 26 runs from t1 to t2 of the slipping process: 1 s at 6 kW, then locked for 1 s,
    then a re-slip at the same power for 0.5 s that the engagement's loss must not count."""
    trace = synthetic_trace()
    t = trace["t"]
    again = (t >= 3.0) & (t < 3.5)
    trace["clutch_state"] = np.where(again, 1, trace["clutch_state"])
    trace["T_c"] = np.where(again, -200.0, trace["T_c"])
    trace["w_e"] = np.where(again, 90.0, trace["w_e"])
    result = metrics.compute(trace)
    assert_allclose(result["friction_loss_kj"], 6.0, rtol=2e-3)
    assert result["slip_end_s"] == pytest.approx(2.0, abs=DT)


def test_plates_that_touch_and_break_away_have_not_ended_the_slip() -> None:
    """A lock shorter than LOCK_HOLD_S is part of the slip; the slip ends at the lock that holds."""
    trace = synthetic_trace()
    t = trace["t"]
    touch = (t >= 1.5) & (t < 1.5 + 0.5 * metrics.LOCK_HOLD_S)
    trace["clutch_state"] = np.where(touch, 2, trace["clutch_state"])
    trace["T_c"] = np.where(touch, 0.0, trace["T_c"])
    result = metrics.compute(trace)
    assert result["slip_end_s"] == pytest.approx(2.0, abs=DT)
    assert_allclose(result["friction_loss_kj"], 6.0 * (1.0 - 0.5 * metrics.LOCK_HOLD_S),
                    rtol=3e-3)


def test_jerk_and_velocity_error_are_the_slips_and_what_follows_the_lock_is_apart() -> None:
    """A disturbance from 0.2 s after the lock (t2 = 2 s) is not in the headline figures
    (the zero-phase filter smears a little of it back over t2) but in the after-lock ones."""
    trace = synthetic_trace()
    t = trace["t"]
    late = t > 2.2
    trace["a"] = np.where(late, np.sin(10.0 * (t - 2.2)), 0.0)  # 1.6 Hz, as a torsional mode
    trace["v"] = np.where(late & (t < 2.0 + metrics.AFTER_LOCK_S), 6.0, trace["v"])
    result = metrics.compute(trace)
    assert result["max_jerk"] < 0.05
    assert result["max_jerk_after_lock"] == pytest.approx(10.0, rel=0.03)  # |d/dt sin(10 t)|
    assert result["max_velocity_error_pct"] == 0.0
    assert result["max_velocity_error_after_lock_pct"] == pytest.approx(10.0)  # (6 - 5.5) / 5
    assert result["max_jerk_whole_run"] >= result["max_jerk_after_lock"]


def test_the_engagements_own_velocity_error_is_measured_from_its_value_at_t1() -> None:
    """v 10 % above target at t1, then 4 % below it at the slip's worst: the engagement added
    14 % of the target (its own figure), the largest absolute error is 10 %."""
    trace = synthetic_trace()
    t = trace["t"]
    trace["v"] = np.where((t > 1.4) & (t < 1.6), 4.8, trace["v"])
    result = metrics.compute(trace)
    assert result["max_velocity_error_pct"] == pytest.approx(14.0)
    assert result["max_velocity_error_abs_pct"] == pytest.approx(10.0)


def test_the_lock_instant_is_in_the_jerk_window_what_follows_it_is_not() -> None:
    """A jerk pulse centred on t2 counts for the slip; the same pulse 0.2 s later does not."""
    for centre, inside in ((2.0, True), (2.2, False)):
        trace = synthetic_trace()
        t = trace["t"]
        trace["a"] = np.exp(-(((t - centre) / 0.03) ** 2))  # 1 m/s^2 bump
        result = metrics.compute(trace)
        assert (result["max_jerk"] > 10.0) is inside, centre
        assert result["max_jerk_after_lock"] > 10.0


def test_the_ecus_clutch_torque_error_over_the_slip() -> None:
    trace = synthetic_trace()
    assert "clutch_torque_error_rms_nm" not in metrics.compute(trace)
    t = trace["t"]
    # 3 Nm too high in the first half of the slip, 4 Nm too low in the second; locked, 50 Nm
    # off (the ECU's engine model): the lock is not the slipping clutch's error
    trace["T_c_ecu"] = trace["T_c"] + np.where(t < 1.5, 3.0, np.where(t < 2.0, -4.0, 50.0))
    result = metrics.compute(trace)
    assert result["clutch_torque_error_max_nm"] == pytest.approx(4.0)
    assert result["clutch_torque_error_rms_nm"] == pytest.approx(math.sqrt(12.5), rel=2e-3)


def test_observables_of_the_slip_start_and_after_the_lock() -> None:
    """The driven plate accelerating at 10 rad/s^2, a clutch step of -100 Nm at t1 = 1 s
    pulling it 9 rad/s below its trend 0.1 s later, and the motor torque settling at 100 Nm."""
    trace = synthetic_trace(seconds=6.0)
    t = trace["t"]
    after = np.clip(t - 1.0, 0.0, None)
    dip = 9.0 * np.sin(np.pi * np.minimum(after / 0.2, 1.0))  # a single swing, back by 1.2 s
    trace["w_m"] = 110.0 + 10.0 * t - dip
    trace["T_c"] = np.where(trace["clutch_state"] == 1, -100.0, 0.0)
    trace["MotorTorqueReq"] = np.where(t < 2.0, 400.0, 100.0)
    result = metrics.compute(trace)
    assert_allclose(result["driven_plate_dip_rpm"], 9.0 * 30.0 / math.pi, rtol=1e-3)
    assert result["clutch_torque_at_slip_start_nm"] == -100.0
    assert result["motor_torque_after_lock_nm"] == pytest.approx(100.0)
    assert result["slip_duration_s"] == pytest.approx(1.0, abs=DT)


def test_a_run_that_ends_before_the_settling_has_no_motor_torque_after_lock() -> None:
    trace = {k: v[: round(3.0 / DT)] for k, v in synthetic_trace().items()}
    trace["MotorTorqueReq"] = np.full_like(trace["t"], 100.0)
    assert math.isnan(metrics.compute(trace)["motor_torque_after_lock_nm"])
