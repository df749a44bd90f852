"""Schema of config/controllers.yaml: the ECU's gains and transition settings, by controller.

Units follow the key names; `ecu_node.calibration` turns these into the control laws' SI
parameter objects.
"""

from __future__ import annotations

from typing import Annotated, Literal

from hevhil.config.schema import Boolean, Choice, Number, Section
from hevhil.errors import ConfigError


class Driver(Section):
    kp: Annotated[float, Number("Nm s/m", 0, 1e6)]
    ki: Annotated[float, Number("Nm/m", 0, 1e6)]
    integral_limit_m: Annotated[float, Number("m", 0, 1e4)]
    accel_filter_s: Annotated[float, Number("s", 0, 10)]
    pedal_lag_s: Annotated[float, Number("s", 0, 5)]


class AntiJerk(Section):
    gain_nm_s_per_rad: Annotated[float, Number("Nm s/rad", 0, 1000)]
    filter_s: Annotated[float, Number("s", 0, 1)]


class EmsGains(Section):
    engine_share: Annotated[float, Number("", 0, 1)]
    engine_torque_limit_nm: Annotated[float, Number("Nm", 0, 5000)]
    engine_rate_nm_per_s: Annotated[float, Number("Nm/s", 1, 1e6)]


class ModeSettings(Section):
    idle_rpm: Annotated[float, Number("rpm", 300, 1500)]
    started_fraction: Annotated[float, Number("", 0.3, 1.0)]
    start_timeout_s: Annotated[float, Number("s", 0.1, 30)]
    sync_time_s: Annotated[float, Number("s", 0, 5)]
    slip_timeout_s: Annotated[float, Number("s", 0.1, 30)]
    lock_confirm_s: Annotated[float, Number("s", 0, 1)]
    lock_blend_s: Annotated[float, Number("s", 0, 5)]
    retry_delay_s: Annotated[float, Number("s", 0, 600)]


class Idle(Section):
    kp: Annotated[float, Number("Nm s/rad", 0, 1e4)]
    ki: Annotated[float, Number("Nm/rad", 0, 1e5)]
    integral_limit_rad: Annotated[float, Number("rad", 0, 1e4)]
    torque_max_nm: Annotated[float, Number("Nm", 0, 5000)]


class ClutchRamp(Section):
    kiss_force_n: Annotated[float, Number("N", 0, 1e5)]
    ramp_rate_n_per_s: Annotated[float, Number("N/s", 1, 1e6)]
    lock_rate_n_per_s: Annotated[float, Number("N/s", 1, 1e7)]


class ClutchTorqueSource(Section):
    source: Annotated[Literal["estimate", "measured"], Choice("estimate", "measured")]


class Surface(Section):
    k: Annotated[float, Number("", 1e-6, 1e6)]
    alpha_per_s: Annotated[float, Number("1/s", 1e-3, 1000)]
    chi_nm: Annotated[float, Number("Nm", 0, 5000)]
    sigma_rad_s: Annotated[float, Number("rad/s", 1e-6, 100)]


class GpSmcSettings(Section):
    step_s: Annotated[float, Number("s", 0, 0.05)]
    scheme: Annotated[Literal["group_preserving", "classical_rk4"],
                      Choice("group_preserving", "classical_rk4")]


class DelayCompensation(Section):
    enabled: Annotated[bool, Boolean()]
    horizon_s: Annotated[float, Number("s", 0, 0.1)]
    rate_filter_s: Annotated[float, Number("s", 0, 1)]


class FuzzyPi(Section):
    kp_min: Annotated[float, Number("Nm s/rad", 0, 1e4)]
    kp_max: Annotated[float, Number("Nm s/rad", 0, 1e4)]
    ki_min: Annotated[float, Number("Nm/rad", 0, 1e5)]
    ki_max: Annotated[float, Number("Nm/rad", 0, 1e5)]
    e_full_scale_rad_s: Annotated[float, Number("rad/s", 1e-3, 1e4)]
    de_full_scale_rad_s2: Annotated[float, Number("rad/s^2", 1e-3, 1e6)]
    de_filter_s: Annotated[float, Number("s", 0, 1)]
    integral_limit_rad: Annotated[float, Number("rad", 0, 1e4)]


class ControllersConfig(Section):
    """controllers.yaml: one section per controller."""

    driver: Driver
    anti_jerk: AntiJerk
    ems: EmsGains
    mode: ModeSettings
    idle: Idle
    clutch: ClutchRamp
    clutch_torque: ClutchTorqueSource
    surface: Surface
    gp_smc: GpSmcSettings
    delay_compensation: DelayCompensation
    fuzzy_pi: FuzzyPi


def check(config: ControllersConfig, where: str) -> None:
    """What the leaves cannot see: each gain range of Eq. 22-23 must have min <= max."""
    fuzzy = config.fuzzy_pi
    for gain, low, high in (("kp", fuzzy.kp_min, fuzzy.kp_max), ("ki", fuzzy.ki_min, fuzzy.ki_max)):
        if low > high:
            raise ConfigError(f"{where}: fuzzy_pi.{gain}_max: expected at least "
                              f"fuzzy_pi.{gain}_min ({low:g}), got {high:g}")
