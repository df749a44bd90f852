"""Drive cycle, driver, EMS, PI, engagement profiles and the nominal vehicle data."""

from __future__ import annotations

import math
import shutil
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ecu_node.drive_cycle import DriveCycle
from ecu_node.driver import Driver, DriverParams
from ecu_node.ems import Ems, EmsParams
from ecu_node.engagement import ClutchSchedule, ramp_force, toward_full_clamp
from ecu_node.params import nominal_from_config
from ecu_node.pi import PI
from ecu_node.smc import torque_limit
from hevhil.compiled import params_record
from hevhil.config import CONFIG_FILES, load_config
from hevhil.errors import ConfigError

CONFIG = load_config("config")
NOMINAL = nominal_from_config(CONFIG.vehicle, CONFIG.scenario)


def test_drive_cycle_interpolates_and_differentiates() -> None:
    cycle = DriveCycle([[0.0, 0.0], [1.0, 0.0], [11.0, 36.0], [20.0, 36.0]])
    assert_allclose(cycle.speed(6.0), 5.0)  # 18 km/h
    assert_allclose(cycle.accel(6.0), 1.0)
    assert cycle.accel(0.5) == 0.0 and cycle.accel(15.0) == 0.0
    # after its last point (20 s) the cycle repeats: lap 2 is lap 1 again
    assert cycle.accel(25.0) == cycle.accel(5.0) == 1.0
    assert_allclose(cycle.speed(30.0), cycle.speed(10.0))
    with pytest.raises(ValueError, match="t increasing"):
        DriveCycle([[0.0, 0.0], [0.0, 5.0]])


def test_nominal_parameters_from_vehicle_yaml() -> None:
    assert_allclose(NOMINAL.ratio, 2.26 * 4.9)  # Table 1's third gear, i_0
    assert_allclose(NOMINAL.j_eq, 0.8 + (70.0 + 15000.0 * 0.25) / (2.26 * 4.9) ** 2)
    # 20 km/h puts the motor near 1170 r/min (vehicle.yaml's gearbox comment).
    assert_allclose(20 / 3.6 / NOMINAL.r_w * NOMINAL.ratio * 30 / math.pi, 1170, rtol=0.01)
    # Road load: rolling + the paper's aero term C_D A v^2 / 21.15 (Eq. 2, v in km/h).
    expected = (15000 * 9.81 * 0.008 * math.tanh(5.0 / 0.05) + 4.5 * 18.0**2 / 21.15) * 0.5
    assert_allclose(NOMINAL.road_torque(5.0), expected)
    h = 1e-4  # the analytic road-load gradient matches a finite difference
    w = 120.0
    fd = (NOMINAL.road_torque((w + h) * 0.5 / NOMINAL.ratio)
          - NOMINAL.road_torque((w - h) * 0.5 / NOMINAL.ratio)) / (2 * h)
    assert_allclose(NOMINAL.road_gradient(w), fd, rtol=1e-5)


@pytest.mark.parametrize(("name", "old", "new", "said"), [
    ("scenario", "\ngear: 3", "\ngear: 2",
     r"scenario\.yaml: gear: .* is for gear 3, but the scenario asks for gear 2$"),
    ("controllers", "kp_max: 10.0", "kp_max: 1.0",
     r"controllers\.yaml: fuzzy_pi\.kp_max: expected at least fuzzy_pi\.kp_min \(2\), got 1$"),
])
def test_what_one_file_cannot_check_is_a_config_error_before_anything_runs(
        tmp_path, name: str, old: str, new: str, said: str) -> None:
    """The gearbox's ratio must be for the scenario's gear; a fuzzy gain range must not be
    upside down."""
    for each in CONFIG_FILES:
        shutil.copy(CONFIG.folder / f"{each}.yaml", tmp_path)
    changed = tmp_path / f"{name}.yaml"
    assert old in changed.read_text()
    changed.write_text(changed.read_text().replace(old, new))
    with pytest.raises(ConfigError, match=said):
        load_config(tmp_path)


DRIVER = DriverParams(kp=6000.0, ki=1500.0, integral_limit=2.0, accel_filter=0.5,
                      pedal_lag=0.2)


def test_driver_holds_cruise_with_feedforward_only() -> None:
    driver = Driver(DRIVER, NOMINAL)
    u = driver.step(6.0, 6.0, 0.0, 0.002)
    assert_allclose(u, NOMINAL.road_torque(6.0))
    assert driver.terms["p"] == 0.0


def test_driver_demand_clamped_and_integral_frozen() -> None:
    driver = Driver(DRIVER, NOMINAL)
    t_max = (NOMINAL.engine_t_max + NOMINAL.motor_t_max) * NOMINAL.ratio
    for _ in range(1500):
        u = driver.step(0.0, 30.0, 0.0, 0.002)
        assert u <= t_max
    assert_allclose(u, t_max, rtol=1e-6) and driver.pi.integral == 0.0


def test_driver_demand_follows_its_intent_through_the_pedal_lag() -> None:
    """A step of intent reaches the demand as a first-order lag: 63 % after pedal_lag."""
    driver = Driver(DRIVER, NOMINAL)
    driver.step(6.0, 6.0, 0.0, 0.002)  # in balance at cruise
    start = driver.demand
    intent = []
    for _ in range(round(0.2 / 0.002)):
        u = driver.step(6.0, 6.1, 0.0, 0.002)  # 0.1 m/s below target from now on
        intent.append(driver.terms["intent"])
    rise = (u - start) / (intent[-1] - start)
    assert_allclose(rise, 1.0 - math.exp(-1.0), atol=0.02)


def test_pi_closed_loop_removes_offset() -> None:
    pi, x = PI(kp=2.0, ki=4.0, u_min=-10.0, u_max=10.0), 0.0
    for _ in range(5000):  # x' = u - 1 (a constant disturbance the integral must remove)
        x += 0.002 * (pi.step(1.0 - x, 0.002) - 1.0)
    assert_allclose(x, 1.0, atol=1e-4)
    assert_allclose(pi.terms["i"], 1.0, atol=1e-3)


EMS_PARAMS = EmsParams(engine_share=0.8, engine_torque_limit=600.0, engine_rate=1e9,
                       engine_t_max=800.0, engine_p_max=162e3, motor_t_max=850.0,
                       motor_p_max=95e3)
EMS = Ems(EMS_PARAMS)  # rate limit out of the way: the split alone


def test_ems_ev_gives_the_motor_everything_within_limits() -> None:
    assert EMS.ev(300.0, 120.0).motor == 300.0 and EMS.ev(300.0, 120.0).engine == 0.0
    assert_allclose(EMS.ev(2000.0, 200.0).motor, 95e3 / 200.0)
    assert_allclose(EMS.ev(-2000.0, 50.0).motor, -850.0)


@pytest.mark.parametrize("demand", np.linspace(-900.0, 1700.0, 27))
@pytest.mark.parametrize("w", [80.0, 125.0, 250.0])
def test_ems_hybrid_split_adds_up_within_limits(demand: float, w: float) -> None:
    EMS.start_hybrid(0.0)
    engine = EMS.hybrid(float(demand), w, 0.002, 0.0).engine  # the command, rate unlimited
    split = EMS.hybrid(float(demand), w, 0.002, engine)  # ... once the engine gives it
    e_lim, m_lim = torque_limit(800.0, 162e3, w), torque_limit(850.0, 95e3, w)
    assert 0.0 <= split.engine <= e_lim + 1e-9
    assert abs(split.motor) <= m_lim + 1e-9
    if -m_lim <= demand <= e_lim + m_lim:
        assert_allclose(split.engine + split.motor, demand, atol=1e-9)


def test_ems_engine_share_and_efficient_limit() -> None:
    assert_allclose(EMS.hybrid(400.0, 125.0, 0.002, 320.0).engine, 320.0)
    assert_allclose(EMS.hybrid(1000.0, 125.0, 0.002, 600.0).engine, 600.0)
    assert_allclose(EMS.hybrid(1000.0, 125.0, 0.002, 600.0).motor, 400.0)


def test_ems_engine_rises_at_its_rate_and_the_motor_fills_what_it_does_not_give() -> None:
    ems = Ems(replace(EMS_PARAMS, engine_rate=100.0))
    ems.start_hybrid(20.0)
    for k in range(1, 501):
        split = ems.hybrid(400.0, 125.0, 0.002, engine_acting=15.0)
        assert_allclose(split.engine, min(20.0 + 100.0 * 0.002 * k, 320.0))
    assert_allclose(split.motor, 400.0 - 15.0)  # the demand beyond the torque acting now
    split = ems.hybrid(100.0, 125.0, 0.002, engine_acting=80.0)
    assert_allclose(split.engine, 80.0)  # a falling share is followed at once


SCHED = params_record(ClutchSchedule(kiss_force=300.0, ramp_rate=1000.0, lock_rate=30000.0,
                                     max_force=15000.0))[0]


def test_clutch_ramps() -> None:
    assert ramp_force(SCHED, 0.0) == 300.0
    assert_allclose(ramp_force(SCHED, 1.0), 1300.0)
    assert ramp_force(SCHED, 100.0) == 15000.0
    assert toward_full_clamp(SCHED, 14990.0, 0.002) == 15000.0
