"""What the ECU takes from the DBC: its control period, the cases and their numbers, and the
ranges of the signals it sends.

The control laws stay pure: they read no file and touch no bus. Whoever loaded the DBC (the
node at start-up, the in-process harness) builds `EcuProtocol.from_dbc(dbc)` and hands it to
`Ecu`. The value tables the laws switch on (DriveMode, ClutchState) are typed enums that
`load_dbc` has checked against the DBC (`hevhil.protocol.tables`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from hevhil.protocol.dbc import Dbc

SENT = ("ECU_Command", "ECU_Status")  # the messages whose signal ranges the ECU saturates to


@dataclass(frozen=True)
class EcuProtocol:
    """The DBC's facts the ECU's laws need, as plain numbers."""

    control_period_s: float  # the first step's dt (later steps take the time between steps)
    case_codes: Mapping[str, int]  # case label -> Case number (the Case value table)
    ranges: Mapping[str, tuple[float, float]]  # signal -> (min, max) of what the ECU sends

    @classmethod
    def from_dbc(cls, dbc: Dbc) -> EcuProtocol:
        ranges = {signal.name: (signal.minimum, signal.maximum)
                  for name in SENT for signal in dbc.layout(name).signals}
        return cls(control_period_s=dbc.control_period_ns / 1e9,
                   case_codes={case: dbc.case_code(case) for case in dbc.cases}, ranges=ranges)

    @property
    def cases(self) -> tuple[str, ...]:
        return tuple(self.case_codes)

    def clamp(self, signal: str, value: float) -> float:
        """`value` inside `signal`'s DBC range."""
        low, high = self.ranges[signal]
        return min(max(value, low), high)
