"""Schema of config/controllers.yaml: the ECU's gains and transition settings, by controller."""

from collections.abc import Mapping
from typing import Any

from hevhil.config import Boolean, Choice, Number
from hevhil.errors import ConfigError

SCHEMA: dict[str, Any] = {
    "driver": {
        "kp": Number("Nm s/m", 0, 1e6),
        "ki": Number("Nm/m", 0, 1e6),
        "integral_limit_m": Number("m", 0, 1e4),
        "accel_filter_s": Number("s", 0, 10),
        "pedal_lag_s": Number("s", 0, 5),
    },
    "anti_jerk": {
        "gain_nm_s_per_rad": Number("Nm s/rad", 0, 1000),
        "filter_s": Number("s", 0, 1),
    },
    "ems": {
        "engine_share": Number("", 0, 1),
        "engine_torque_limit_nm": Number("Nm", 0, 5000),
        "engine_rate_nm_per_s": Number("Nm/s", 1, 1e6),
    },
    "mode": {
        "idle_rpm": Number("rpm", 300, 1500),
        "started_fraction": Number("", 0.3, 1.0),
        "start_timeout_s": Number("s", 0.1, 30),
        "sync_time_s": Number("s", 0, 5),
        "slip_timeout_s": Number("s", 0.1, 30),
        "lock_confirm_s": Number("s", 0, 1),
        "lock_blend_s": Number("s", 0, 5),
        "retry_delay_s": Number("s", 0, 600),
    },
    "idle": {
        "kp": Number("Nm s/rad", 0, 1e4),
        "ki": Number("Nm/rad", 0, 1e5),
        "integral_limit_rad": Number("rad", 0, 1e4),
        "torque_max_nm": Number("Nm", 0, 5000),
    },
    "clutch": {
        "kiss_force_n": Number("N", 0, 1e5),
        "ramp_rate_n_per_s": Number("N/s", 1, 1e6),
        "lock_rate_n_per_s": Number("N/s", 1, 1e7),
    },
    "clutch_torque": {
        "source": Choice("estimate", "measured"),
    },
    "surface": {
        "k": Number("", 1e-6, 1e6),
        "alpha_per_s": Number("1/s", 1e-3, 1000),
        "chi_nm": Number("Nm", 0, 5000),
        "sigma_rad_s": Number("rad/s", 1e-6, 100),
    },
    "gp_smc": {
        "step_s": Number("s", 0, 0.05),
        "scheme": Choice("group_preserving", "classical_rk4"),
    },
    "delay_compensation": {
        "enabled": Boolean(),
        "horizon_s": Number("s", 0, 0.1),
        "rate_filter_s": Number("s", 0, 1),
    },
    "fuzzy_pi": {
        "kp_min": Number("Nm s/rad", 0, 1e4),
        "kp_max": Number("Nm s/rad", 0, 1e4),
        "ki_min": Number("Nm/rad", 0, 1e5),
        "ki_max": Number("Nm/rad", 0, 1e5),
        "e_full_scale_rad_s": Number("rad/s", 1e-3, 1e4),
        "de_full_scale_rad_s2": Number("rad/s^2", 1e-3, 1e6),
        "de_filter_s": Number("s", 0, 1),
        "integral_limit_rad": Number("rad", 0, 1e4),
    },
}


def check(data: Mapping[str, Any], where: str) -> None:
    """What the leaves cannot see: each gain range of Eq. 22-23 must have min <= max."""
    fuzzy = data["fuzzy_pi"]
    for gain in ("kp", "ki"):
        low, high = fuzzy[f"{gain}_min"], fuzzy[f"{gain}_max"]
        if low > high:
            raise ConfigError(f"{where}: fuzzy_pi.{gain}_max: expected at least "
                              f"fuzzy_pi.{gain}_min ({low:g}), got {high:g}")
