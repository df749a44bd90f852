"""A run's time series, recorded one plant step at a time.

Both the in-process simulation and the plant node record into a `Trace`, so the
metrics and the report see the same columns however the run was made.
"""

from __future__ import annotations

import math
import operator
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
    """Rows of floats, appended per step; `arrays()` hands them to numpy as columns.

    A row is one tuple (a plant step's cost is a few microseconds now, so the recording must
    be cheaper still); the units are converted once, on the whole column."""

    def __init__(self) -> None:
        self.names = ("t", "v_target", *COLUMNS, *COMMANDS)
        self._measured = operator.itemgetter(*(signal for signal, _ in COLUMNS.values()))
        self._factors = (KMH, *(factor for _, factor in COLUMNS.values()))
        self._rows: list[tuple[float, ...]] = []

    def record(self, t: float, v_target_kmh: float, measurements: Mapping[str, float],
               commands: Mapping[str, float]) -> None:
        get = commands.get
        self._rows.append((t, v_target_kmh, *self._measured(measurements),
                           *[get(name, 0.0) for name in COMMANDS]))

    def __len__(self) -> int:
        return len(self._rows)

    def arrays(self) -> dict[str, np.ndarray]:
        table = np.array(self._rows, dtype=float).reshape(len(self._rows), len(self.names))
        columns = {name: table[:, i].copy() for i, name in enumerate(self.names)}
        converted = self.names[1:1 + len(self._factors)]  # v_target and the COLUMNS
        for name, factor in zip(converted, self._factors, strict=True):
            if factor != 1.0:
                columns[name] *= factor
        return columns
