"""The paper's three cases (its Table 4) in process: the same plant, cycle and clutch schedule.

The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317. What these tests hold is what the
faithful cases measure (README, "The results beside the paper's Table 5"), including where they
fall short of the paper's ordering: case II's friction loss is above case I's, and cases II and
III tie on the velocity error. Those two are pinned by the tolerance bands, not asserted away.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hevhil import metrics
from hevhil.cli import main
from hevhil.config import load_config
from hevhil.simulate import CASES, simulate

METRICS = ("friction_loss_kj", "max_jerk", "max_velocity_error_pct")
OBSERVABLES = ("slip_duration_s", "driven_plate_dip_rpm", "clutch_torque_at_slip_start_nm",
               "motor_torque_after_lock_nm")
# Measured with the shipped configuration (hevhil simulate --all --json, 30 s). The run is
# deterministic, so the band only has to absorb floating-point differences across numpy
# builds and small deliberate recalibrations; a factor of 1.5 either way does, while anything
# that doubles or halves a figure (a sign error in a law, a term lost, the active damper
# switched back on: case I's jerk 1.98 -> 1.16) fails.
MEASURED = {
    "I": {"friction_loss_kj": 2.32, "max_jerk": 1.98, "max_velocity_error_pct": 1.80},
    "II": {"friction_loss_kj": 2.47, "max_jerk": 0.112, "max_velocity_error_pct": 0.0952},
    "III": {"friction_loss_kj": 0.298, "max_jerk": 0.0713, "max_velocity_error_pct": 0.0952},
}
BAND = 1.5


@pytest.fixture(scope="module")
def results() -> dict:
    config = load_config()
    return {case: simulate(config, case) for case in CASES}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("metric", METRICS)
def test_each_metric_within_its_band(results: dict, case: str, metric: str) -> None:
    value, measured = results[case].metrics[metric], MEASURED[case][metric]
    assert measured / BAND <= value <= measured * BAND, f"case {case} {metric}: {value:.4g}"


@pytest.mark.parametrize("metric", ["max_jerk", "max_velocity_error_pct"])
def test_motor_coordination_beats_none(results: dict, metric: str) -> None:
    """Case II's SMC against case I's EMS commands: far lower jerk and velocity error."""
    assert results["II"].metrics[metric] < 0.2 * results["I"].metrics[metric]


@pytest.mark.parametrize("metric", ["friction_loss_kj", "max_jerk"])
def test_case_iii_at_least_20_percent_better_than_case_ii(results: dict, metric: str) -> None:
    assert results["III"].metrics[metric] <= 0.8 * results["II"].metrics[metric]


def test_case_i_slips_for_at_least_a_second(results: dict) -> None:
    assert results["I"].metrics["slip_duration_s"] >= 1.0


def test_every_case_slips_then_locks_near_the_papers_timeline(results: dict) -> None:
    for case in CASES:
        m = results[case].metrics
        assert 13.0 < m["slip_start_s"] < 14.5, case  # the paper: about 13.62 s
        assert m["slip_start_s"] < m["slip_end_s"] < m["slip_start_s"] + 3.0, case


@pytest.mark.parametrize("case", CASES)
def test_the_papers_observables_are_reported(results: dict, case: str) -> None:
    for key in OBSERVABLES:
        assert math.isfinite(results[case].metrics[key]), key
    assert results[case].metrics["motor_torque_after_lock_nm"] == pytest.approx(100.0, rel=0.3)


def test_only_case_i_dips_the_driven_plate(results: dict) -> None:
    """Uncompensated, the clutch's first torque pulls the driven plate below its trend; the
    motor laws of II and III cancel it (the paper measured 89 and 43 r/min)."""
    dips = {case: results[case].metrics["driven_plate_dip_rpm"] for case in CASES}
    assert dips["I"] > 10.0 and dips["II"] < 0.2 * dips["I"] and dips["III"] < 0.2 * dips["I"]


@pytest.mark.parametrize("case", CASES)
def test_stable_without_active_damping(results: dict, case: str) -> None:
    """The damper is off (controllers.yaml); locked, the clutch never slips again and the
    driveline settles: the jerk the cycle's end of acceleration (18 s) sets off dies away."""
    assert load_config().controllers["anti_jerk"]["gain_nm_s_per_rad"] == 0.0
    trace, m = results[case].trace, results[case].metrics
    t, state = trace["t"], trace["clutch_state"]
    assert not np.any((state == metrics.SLIPPING) & (t > m["slip_end_s"]))
    jerk = np.abs(metrics.jerk(t, trace["a"]))
    kick = np.max(jerk[(t >= 18.0) & (t < 20.0)])
    late = np.max(jerk[t >= 26.0])
    assert late < 0.25 * kick and late < 0.1, (kick, late)


def test_gp_smc_holds_a_laden_bus_the_rigid_smc_does_not() -> None:
    """The plant 20 % heavier than the ECU's model (18 t, a laden bus): case II's rigid law
    feeds the nominal vehicle inertia forward and misses; case III's compliant-shaft law takes
    the shaft's observed twist instead. Measured: velocity error 0.62 % against 0.11 %, jerk
    0.25 against 0.054 m/s^3; with the fuzzy-PI engine on SMC alone, 0.38 % and 0.27."""
    config = load_config()
    laden = {**config.vehicle, "vehicle": {**config.vehicle["vehicle"],
                                           "mass": 1.2 * config.vehicle["vehicle"]["mass"]}}
    ii, iii = (simulate(config, case, plant_vehicle=laden, duration_s=17.0).metrics
               for case in ("II", "III"))
    for metric in ("max_jerk", "max_velocity_error_pct"):
        assert iii[metric] <= 0.5 * ii[metric], metric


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
    for key in ("case", *METRICS, "slip_start_s", "slip_end_s", *OBSERVABLES):
        assert key in out
    assert out["case"] == "II"


def test_unknown_case_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--case", "IV"])
    assert info.value.code == 2
    assert "invalid choice: 'IV'" in capsys.readouterr().err
