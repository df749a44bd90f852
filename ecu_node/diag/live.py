"""The live values the control loop publishes each step for the diagnostic server to read.

The loop builds one frozen `LiveValues` after its step and hands it to `LiveBoard.publish`;
the server takes `latest()`. Publishing is one reference store, which is atomic in CPython, so
a reader sees one whole step's values or the previous step's, never a mix, and the loop takes
no lock. The server never reads the controller objects themselves.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class LiveValues:
    """One control step as the diagnostic server sees it (DBC raw codes for case and mode)."""

    time_s: float
    case: int  # ECU_Status.Case raw value
    mode: int  # ECU_Command.DriveMode raw value
    vehicle_speed_kmh: float
    sliding_surface: float  # rad/s
    fuzzy_kp: float
    fuzzy_ki: float
    lateness_p99_us: float
    overruns: int
    clutch_slipping: bool  # calibration writes and resets are refused while it slips


class LiveBoard:
    """The latest published `LiveValues`, or None before the first control step."""

    def __init__(self) -> None:
        self._latest: LiveValues | None = None

    def publish(self, values: LiveValues) -> None:
        self._latest = values

    def latest(self) -> LiveValues | None:
        return self._latest


# The live DIDs of hevhil.protocol.uds.catalog by name, and the field each one reads.
READERS: dict[str, Callable[[LiveValues], float | int]] = {
    "case": lambda v: v.case,
    "mode": lambda v: v.mode,
    "sliding_surface": lambda v: v.sliding_surface,
    "fuzzy_kp": lambda v: v.fuzzy_kp,
    "fuzzy_ki": lambda v: v.fuzzy_ki,
    "lateness_p99": lambda v: v.lateness_p99_us,
    "overruns": lambda v: v.overruns,
    "ecu_time": lambda v: v.time_s,
    "vehicle_speed": lambda v: v.vehicle_speed_kmh,
}
