"""The paper's three cases (its Table 4) in process: the same plant, cycle and clutch schedule.

The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317.

What the comparison is asked to show, asserted where our faithful cases meet it: I > II > III on
the jerk and the velocity error, III at least 20 % better than II on every metric, case I
slipping at least a second, the paper's observables reported. Where our cases depart from the
paper (case II's friction loss is 6 % above case I's, the paper's 18 % below; the driven-plate
dips and the absolute figures are far from the paper's), no test asserts or cites the paper's
figure: the REGRESSION PINS below hold our own figures in a band, each with its reason, so that
a change that moves them is seen and explained (README, "The results beside the paper's
Table 5").
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hevhil.cli import main
from hevhil.config import load_config
from hevhil.harness.simulate import simulate
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime import metrics

CASES = load_dbc().cases  # the DBC's Case value table

METRICS = ("friction_loss_kj", "max_jerk", "max_velocity_error_pct")
OBSERVABLES = ("slip_duration_s", "driven_plate_dip_rpm", "clutch_torque_at_slip_start_nm",
               "motor_torque_after_lock_nm")
# REGRESSION PINS: our figures (hevhil simulate --all --json, the shipped configuration), not
# the paper's. The run is deterministic (the same bytes run after run), so a band only has to
# absorb floating-point differences across numpy builds and small deliberate recalibrations,
# and each metric gets the band its own sensitivity calls for (measured on the shipped cases):
PINNED = {
    "I": {"friction_loss_kj": 2.372, "max_jerk": 0.560, "max_velocity_error_pct": 1.600,
          "driven_plate_dip_rpm": 17.24},
    "II": {"friction_loss_kj": 2.525, "max_jerk": 0.0569, "max_velocity_error_pct": 0.1177,
           "driven_plate_dip_rpm": 1.52},
    "III": {"friction_loss_kj": 0.3022, "max_jerk": 0.0188, "max_velocity_error_pct": 0.0300,
            "driven_plate_dip_rpm": 1.10},
}
BANDS = {
    # An integral over the whole slip: the DBC's quantisation moves it 0.7-1.7 %, 10 % more
    # engine friction in the plant 2-3.5 %, 1 % more lining mu under 1 %. 10 % either way takes
    # those; a figure that moves more was recalibrated (and the README says so) or broken.
    "friction_loss_kj": 1.1,
    # Maxima of a differentiated, filtered signal, and in cases II and III tiny ones (0.02-0.06
    # m/s^3): 1 % more mu moves III's 16 %, 10 % more engine friction 26 %, a 0.1 % heavier
    # plant 5 %. A factor of 1.5 either way takes that; a law's term lost or its sign wrong,
    # the damper or the delay compensation on by default move them 2x or more.
    "max_jerk": 1.5,
    # The same kind of figure (a largest error, 0.03 % in case III): a 0.1 % heavier plant
    # moves III's 7 %, 10 % more engine friction 11 %. 1.5 for the same reason.
    "max_velocity_error_pct": 1.5,
    "driven_plate_dip_rpm": 1.5,  # a largest dip of a few r/min in II and III: as the jerk
}


def in_band(key: str, value: float, pinned: float) -> bool:
    return pinned / BANDS[key] <= value <= pinned * BANDS[key]


@pytest.fixture(scope="module")
def results() -> dict:
    config = load_config()
    return {case: simulate(config, case) for case in CASES}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("key", [*METRICS, "driven_plate_dip_rpm"])
def test_regression_pins(results: dict, case: str, key: str) -> None:
    """Our own figures within their band (each band's reason is at BANDS)."""
    value = results[case].metrics[key]
    assert in_band(key, value, PINNED[case][key]), f"case {case} {key}: {value:.4g}"


@pytest.mark.parametrize("case", sorted(PINNED))
@pytest.mark.parametrize("key", METRICS)
def test_a_drift_of_a_factor_two_leaves_every_band(case: str, key: str) -> None:
    pinned = PINNED[case][key]
    assert not in_band(key, 2.0 * pinned, pinned) and not in_band(key, pinned / 2.0, pinned)
    if key == "friction_loss_kj":  # and for the integral, a fifth more or less already does
        assert not in_band(key, 1.2 * pinned, pinned)
        assert not in_band(key, pinned / 1.2, pinned)


@pytest.mark.parametrize("metric", ["max_jerk", "max_velocity_error_pct"])
def test_jerk_and_velocity_error_fall_from_case_i_to_ii_to_iii(results: dict,
                                                                metric: str) -> None:
    values = [results[case].metrics[metric] for case in CASES]
    assert values[0] > values[1] > values[2], values


def test_friction_loss_is_lowest_in_case_iii(results: dict) -> None:
    """The engine's speed regulation closes the slip: III below I and II. (I > II, the paper's
    ordering, is not met: README.)"""
    loss = {case: results[case].metrics["friction_loss_kj"] for case in CASES}
    assert loss["III"] < loss["I"] and loss["III"] < loss["II"], loss


@pytest.mark.parametrize("metric", METRICS)
def test_case_iii_at_least_20_percent_better_than_case_ii(results: dict, metric: str) -> None:
    assert results["III"].metrics[metric] <= 0.8 * results["II"].metrics[metric]


def test_case_i_slips_for_at_least_a_second(results: dict) -> None:
    """Asked of the comparison; the clutch ramp was chosen to meet it (controllers.yaml), so
    this holds a calibration, not a reproduction."""
    assert results["I"].metrics["slip_duration_s"] >= 1.0


def test_every_case_slips_then_locks_near_the_papers_timeline(results: dict) -> None:
    for case in CASES:
        m = results[case].metrics
        assert 13.0 < m["slip_start_s"] < 14.5, case  # the paper's mode transition: 13.62 s
        assert m["slip_start_s"] < m["slip_end_s"] < m["slip_start_s"] + 3.0, case


@pytest.mark.parametrize("case", CASES)
def test_the_papers_observables_are_reported(results: dict, case: str) -> None:
    for key in OBSERVABLES:
        assert math.isfinite(results[case].metrics[key]), key


def test_motor_torque_after_lock_is_near_100_nm_by_calibration(results: dict) -> None:
    """CALIBRATED, not reproduced: the EMS's engine share (0.8) was chosen so that the motor
    settles near the paper's 100 Nm after the lock; this holds that choice."""
    for case in CASES:
        assert results[case].metrics["motor_torque_after_lock_nm"] == pytest.approx(100.0,
                                                                                    rel=0.3)


def test_the_motor_laws_take_the_clutchs_drag_off_the_driven_plate(results: dict) -> None:
    """Uncompensated, the clutch's first torque pulls the driven plate below its trend; the
    motor laws of II and III take most of it (the same direction as the paper's 89 and 43
    r/min; how much, our regression pins hold)."""
    dips = {case: results[case].metrics["driven_plate_dip_rpm"] for case in CASES}
    assert dips["I"] > 10.0 and dips["II"] < dips["I"] and dips["III"] < dips["I"], dips


def test_the_clutch_torque_estimate_is_the_plants_at_the_nominal_mu(results: dict) -> None:
    """Eq. 3 on the ECU's own clamp-force command, with the plant's mu equal to the nominal:
    within a Nm rms of the plant's clutch torque over the slipping samples (the largest errors
    are the samples where the clutch changes state between two control steps)."""
    for case in CASES:
        assert results[case].metrics["clutch_torque_error_rms_nm"] < 1.0, case


@pytest.mark.parametrize("case", CASES)
def test_stable_without_active_damping(results: dict, case: str) -> None:
    """The damper is off (controllers.yaml); locked, the clutch never slips again and the
    driveline settles: the jerk the cycle's end of acceleration (18 s) sets off dies away."""
    assert load_config().controllers.anti_jerk.gain_nm_s_per_rad == 0.0
    trace, m = results[case].trace, results[case].metrics
    t, state = trace["t"], trace["clutch_state"]
    assert not np.any((state == metrics.SLIPPING) & (t > m["slip_end_s"]))
    jerk = np.abs(metrics.jerk(t, trace["a"]))
    kick = np.max(jerk[(t >= 18.0) & (t < 20.0)])
    late = np.max(jerk[t >= 26.0])
    assert late < 0.25 * kick and late < 0.1, (kick, late)


def _with(vehicle, section: str, **values):
    """The plant's vehicle.yaml with some keys of one section replaced (typed, frozen)."""
    part = getattr(vehicle, section).model_copy(update=values)
    return vehicle.model_copy(update={section: part})


def test_gp_smc_holds_a_laden_bus_the_rigid_smc_does_not() -> None:
    """The plant 20 % heavier than the ECU's model (18 t, a laden bus): case II's rigid law
    feeds the nominal vehicle inertia forward and misses; case III's compliant-shaft law takes
    the shaft's observed twist instead. Measured: velocity error 0.65 % against 0.024 %, jerk
    0.25 against 0.021 m/s^3 (at the nominal mass 0.118 % and 0.030 %, 0.057 and 0.019)."""
    config = load_config()
    laden = _with(config.vehicle, "vehicle", mass=config.vehicle.vehicle.mass * 1.2)
    ii, iii = (simulate(config, case, plant_vehicle=laden, duration_s=15.5).metrics
               for case in ("II", "III"))
    for metric in ("max_jerk", "max_velocity_error_pct"):
        assert iii[metric] <= 0.5 * ii[metric], metric


@pytest.fixture(scope="module")
def mu_error() -> dict:
    """Cases II and III with the plant's lining mu 0.25 (a hot clutch) and 0.35, the ECU's
    Eq. 3 estimate keeping the nominal 0.3."""
    config = load_config()
    out = {}
    for mu in (0.25, 0.35):
        plant = _with(config.vehicle, "clutch", mu0=mu)
        for case in ("II", "III"):
            out[mu, case] = simulate(config, case, plant_vehicle=plant, duration_s=15.5).metrics
    return out


@pytest.mark.parametrize("mu", [0.25, 0.35])
def test_a_mu_error_is_a_clutch_torque_error_the_laws_carry(mu_error: dict, mu: float) -> None:
    """The estimate misses the plant's clutch torque by the mu error (rms 16 and 14 Nm in
    case II); both laws still lock and keep the engagement's velocity error small, III at least
    20 % below II on it and on the friction loss."""
    ii, iii = mu_error[mu, "II"], mu_error[mu, "III"]
    assert ii["clutch_torque_error_rms_nm"] > 10.0
    for m in (ii, iii):
        assert m["slip_duration_s"] < 1.5 and m["max_velocity_error_pct"] < 0.3
    for metric in ("friction_loss_kj", "max_velocity_error_pct"):
        assert iii[metric] <= 0.8 * ii[metric], (mu, metric)


def test_the_jerk_under_a_mu_error(mu_error: dict) -> None:
    """At mu 0.35 III's jerk stays at least 20 % below II's. REGRESSION PIN at 0.25 (a hot
    clutch): there III's jerk is ABOVE II's (measured 0.049 against 0.034 m/s^3, its peak 18 ms
    before the lock), a departure from the ordering the README reports; the band holds our
    figures so that a change is seen."""
    assert mu_error[0.35, "III"]["max_jerk"] <= 0.8 * mu_error[0.35, "II"]["max_jerk"]
    for case, pinned in (("II", 0.0335), ("III", 0.0486)):
        value = mu_error[0.25, case]["max_jerk"]
        assert in_band("max_jerk", value, pinned), (case, value)


def test_cases_share_plant_and_trajectory_until_the_slip(results: dict) -> None:
    """The cases differ only in the controller, and only from the slip on."""
    start = results["I"].metrics["slip_start_s"]
    before = results["I"].trace["t"] < start - 0.01
    for case in ("II", "III"):
        for column in ("w_e", "w_m", "v", "a", "T_c"):
            assert (results[case].trace[column][before] == results["I"].trace[column][before]).all()


def test_friction_loss_agrees_with_the_plants_energy_books(results: dict) -> None:
    """W_f from the trace (trapezoid at 1 kHz, t1 to t2) against the plant's own integral of
    the whole run: equal, as nothing slips after the lock."""
    for case in CASES:
        from_trace = results[case].metrics["friction_loss_kj"]
        from_plant = results[case].energy["clutch_loss"] / 1000.0
        assert from_trace == pytest.approx(from_plant, rel=0.02), case


def test_simulate_json_has_the_documented_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--case", "II", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("case", *METRICS, "slip_start_s", "slip_end_s", *OBSERVABLES,
                "max_velocity_error_abs_pct", "max_jerk_after_lock",
                "max_velocity_error_after_lock_pct", "clutch_torque_error_rms_nm"):
        assert key in out
    assert out["case"] == "II"


def test_unknown_case_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--case", "IV"])
    assert info.value.code == 2
    assert "invalid choice: 'IV'" in capsys.readouterr().err
