"""A run's time series, recorded one plant step at a time.

Both the in-process simulation and the plant node record into a `Trace`, so the
metrics and the report see the same columns however the run was made.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

RPM = 2.0 * math.pi / 60.0
KMH = 1.0 / 3.6

# column name -> (DBC measurement it comes from, factor to SI)
COLUMNS: dict[str, tuple[str, float]] = {
    "w_e": ("EngineSpeed", RPM),
    "w_m": ("MotorSpeed", RPM),
    "v": ("VehicleSpeed", KMH),
    "a": ("VehicleAccel", 1.0),
    "T_c": ("ClutchTorque", 1.0),
    "T_L": ("LoadTorque", 1.0),
    "clutch_state": ("ClutchState", 1.0),
    "lining_temp": ("LiningTemp", 1.0),
}
COMMANDS = ("EngineTorqueReq", "MotorTorqueReq", "ClutchForceReq", "DriveMode")


class Trace:
    """Columns of floats, appended per step; `arrays()` hands them to numpy."""

    def __init__(self, extra: tuple[str, ...] = ()) -> None:
        names = ("t", "v_target", *COLUMNS, *COMMANDS, *extra)
        self._columns: dict[str, list[float]] = {name: [] for name in names}

    def record(self, t: float, v_target_kmh: float, measurements: Mapping[str, float],
               commands: Mapping[str, float], **extra: float) -> None:
        cols = self._columns
        cols["t"].append(t)
        cols["v_target"].append(v_target_kmh * KMH)
        for name, (signal, factor) in COLUMNS.items():
            cols[name].append(float(measurements[signal]) * factor)
        for name in COMMANDS:
            cols[name].append(float(commands.get(name, 0.0)))
        for name, value in extra.items():
            cols[name].append(value)

    def __len__(self) -> int:
        return len(self._columns["t"])

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(values, dtype=float) for name, values in self._columns.items()}
