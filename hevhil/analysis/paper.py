"""The paper's figures, to stand beside ours.

"A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during Clutch
Slipping Process", Applied Sciences 2022, 12(16), 8317: Table 5, the case descriptions of
Table 4, and the observables its Section 4 reports in the text.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

TITLE = ("A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during "
         "Clutch Slipping Process (Applied Sciences 2022, 12(16), 8317)")
TABLE5 = {
    "I": {"friction_loss_kj": 6.074, "max_jerk": 18.81, "max_velocity_error_pct": 7.37},
    "II": {"friction_loss_kj": 4.983, "max_jerk": 8.65, "max_velocity_error_pct": 3.95},
    "III": {"friction_loss_kj": 1.897, "max_jerk": 4.03, "max_velocity_error_pct": 1.27},
}
# Table 4, and Section 4's words for the engine in cases I and II
CASE_NAMES = {
    "I": "no coordination: motor and engine by the EMS",
    "II": "motor by SMC, engine by the EMS",
    "III": "motor by GP-SMC, engine by fuzzy-PI",
}
METRIC_COLUMNS = (
    ("friction_loss_kj", "friction loss (kJ)"),
    ("max_jerk", "max jerk (m/s^3)"),
    ("max_velocity_error_pct", "max velocity error (%)"),
)
# Section 4's text (case I unless named): "the mode transition occurred around 13.62 s" and
# "Until 15.69 s later, the clutch was completely engaged and in a locked state" (so its slip
# lasts at most the 2.07 s between the two: the transition may begin before the plates touch),
# "the driven plate speed was immediately reduced by about 89 r/min" (43 r/min in case II), "a
# negative torque (-98.7 Nm) on the output shaft of the engine", "the motor torque decreased to
# 100 Nm". (The text also gives case II's max jerk as 7.65 m/s^3, Table 5 as 8.65; the table's
# figure is used.)
OBSERVABLES = {
    "I": {"mode_transition_s": 13.62, "lock_s": 15.69, "slip_duration_s": 15.69 - 13.62,
          "driven_plate_dip_rpm": 89.0, "clutch_torque_at_slip_start_nm": -98.7,
          "motor_torque_after_lock_nm": 100.0},
    "II": {"driven_plate_dip_rpm": 43.0},
    "III": {},
}
OBSERVABLE_COLUMNS = (
    ("slip_duration_s", "slip (s; paper: mode transition to lock)"),
    ("driven_plate_dip_rpm", "driven-plate dip (r/min)"),
    ("clutch_torque_at_slip_start_nm", "clutch torque at the dip (Nm)"),
    ("motor_torque_after_lock_nm", "motor torque after lock (Nm)"),
)
RATIOS = (("II", "I"), ("III", "II"))


def ratios(table: Mapping[str, Mapping[str, float]]) -> dict[str, dict[str, float]]:
    """``{"II/I": {metric: II / I}, "III/II": {...}}`` for the metrics of ``table``."""
    out: dict[str, dict[str, float]] = {}
    for num, den in RATIOS:
        if num in table and den in table:
            out[f"{num}/{den}"] = {key: _ratio(table[num][key], table[den][key])
                                   for key, _ in METRIC_COLUMNS}
    return out


def _ratio(num: float, den: float) -> float:
    if den == 0 or num != num or den != den:
        return math.nan
    return num / den


PAPER_RATIOS = ratios(TABLE5)  # II/I: 0.82, 0.46, 0.54; III/II: 0.38, 0.47, 0.32
