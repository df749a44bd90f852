"""From the typed configuration to the controllers' parameter objects (one place).

controllers.yaml holds gains in the units its keys name; this module converts them, together
with the nominal vehicle data, into the small frozen dataclasses the control laws take.
Case II's SMC and case III's GP-SMC are built from one ``surface`` section and one
``delay_compensation`` section, so the two share ``k``, ``alpha``, ``chi``, ``sigma`` and the
compensation (on or off) by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

from ecu_node.clutch_torque import ClutchModel
from ecu_node.delay_compensation import CompensationParams
from ecu_node.driver import DriverParams
from ecu_node.ems import EmsParams
from ecu_node.engagement import ClutchSchedule
from ecu_node.fuzzy_pi import FuzzyPiParams
from ecu_node.gp_smc import GpSmcParams
from ecu_node.mode_manager import ModeParams
from ecu_node.params import Nominal
from ecu_node.smc import SmcParams, SurfaceParams
from hevhil.config.controllers import AntiJerk, ControllersConfig, Idle
from hevhil.config.scenario import ScenarioConfig


@dataclass(frozen=True)
class Calibration:
    driver: DriverParams
    ems: EmsParams
    mode: ModeParams
    clutch: ClutchSchedule
    clutch_model: ClutchModel
    clutch_torque_source: str  # "estimate" (Eq. 3 on the ECU's data) or "measured" (the bus)
    smc: SmcParams
    gp_smc: GpSmcParams
    fuzzy: FuzzyPiParams
    idle: Idle
    anti_jerk: AntiJerk


def calibrate(n: Nominal, scenario: ScenarioConfig, c: ControllersConfig) -> Calibration:
    """Build every parameter object from nominal data, the scenario and controllers.yaml."""
    sf, dc = c.surface, c.delay_compensation
    surface = SurfaceParams(k=sf.k, alpha=sf.alpha_per_s, chi=sf.chi_nm, sigma=sf.sigma_rad_s)
    compensation = CompensationParams(enabled=dc.enabled, horizon=dc.horizon_s,
                                      motor_lag=n.motor_lag, rate_filter=dc.rate_filter_s)
    smc = SmcParams(surface=surface, j_m=n.j_m, j_e=n.j_e, j_w=n.j_wheel_side, ratio=n.ratio,
                    b_m=n.b_m, b_w=n.b_w, t_max=n.motor_t_max, p_max=n.motor_p_max,
                    compensation=compensation)
    return Calibration(
        driver=_driver(c), ems=_ems(n, c), mode=_mode(scenario, c),
        clutch=ClutchSchedule(kiss_force=c.clutch.kiss_force_n,
                              ramp_rate=c.clutch.ramp_rate_n_per_s,
                              lock_rate=c.clutch.lock_rate_n_per_s,
                              max_force=n.clutch_max_force),
        clutch_model=ClutchModel(torque_per_newton=n.clutch_torque_per_newton,
                                 force_lag=n.clutch_force_lag),
        clutch_torque_source=c.clutch_torque.source,
        smc=smc,
        gp_smc=GpSmcParams(smc=smc, k_s=n.shaft_stiffness, b_s=n.shaft_damping,
                           step=c.gp_smc.step_s, scheme=c.gp_smc.scheme),
        fuzzy=_fuzzy(n, c),
        idle=c.idle,
        anti_jerk=c.anti_jerk,
    )


def _driver(c: ControllersConfig) -> DriverParams:
    dr = c.driver
    return DriverParams(kp=dr.kp, ki=dr.ki, integral_limit=dr.integral_limit_m,
                        accel_filter=dr.accel_filter_s, pedal_lag=dr.pedal_lag_s)


def _ems(n: Nominal, c: ControllersConfig) -> EmsParams:
    return EmsParams(engine_share=c.ems.engine_share,
                     engine_torque_limit=c.ems.engine_torque_limit_nm,
                     engine_rate=c.ems.engine_rate_nm_per_s,
                     engine_t_max=n.engine_t_max, engine_p_max=n.engine_p_max,
                     motor_t_max=n.motor_t_max, motor_p_max=n.motor_p_max)


def _mode(scenario: ScenarioConfig, c: ControllersConfig) -> ModeParams:
    m = c.mode
    return ModeParams(v_on=scenario.v_e_max_kmh, hysteresis=scenario.hysteresis_kmh,
                      idle_rpm=m.idle_rpm, started_fraction=m.started_fraction,
                      start_timeout=m.start_timeout_s, sync_time=m.sync_time_s,
                      slip_timeout=m.slip_timeout_s, lock_confirm=m.lock_confirm_s,
                      lock_blend=m.lock_blend_s, retry_delay=m.retry_delay_s)


def _fuzzy(n: Nominal, c: ControllersConfig) -> FuzzyPiParams:
    fz = c.fuzzy_pi
    return FuzzyPiParams(kp_min=fz.kp_min, kp_max=fz.kp_max, ki_min=fz.ki_min,
                         ki_max=fz.ki_max, e_full=fz.e_full_scale_rad_s,
                         de_full=fz.de_full_scale_rad_s2, de_filter=fz.de_filter_s,
                         u_min=-n.engine_fric_c0, u_max=n.engine_t_max,
                         integral_limit=fz.integral_limit_rad)
