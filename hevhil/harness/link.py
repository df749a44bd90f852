"""What stands between the plant and the ECU when both run in one process.

`Link` sends every value through the DBC's encode/decode (scaling, ranges,
E2E counter and CRC) on the bus's schedule, so the in-process run sees exactly
what a lockstep run over CAN sees. `DirectLink` hands the dicts over unchanged
(no quantisation), for physics checks.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, Self

import can

from hevhil.protocol.codec import Decoder, Encoder
from hevhil.protocol.dbc import CONTROL_MESSAGES, Dbc, load_dbc


class Receiving(Protocol):
    """What stands at the receiving end of a link: a Decoder, or a faulty channel to one."""

    def decode(self, msg: can.Message, now_ns: int) -> dict[str, float] | None: ...


class DirectLink:
    """No bus: the ECU sees the plant's values unquantised, and vice versa."""

    def plant_to_ecu(self, measurements: Mapping[str, float], step: int) -> dict[str, float]:
        return dict(measurements)

    def ecu_to_plant(self, commands: Mapping[str, float], step: int) -> dict[str, float]:
        return dict(commands)


class Link:
    """The DBC's frames, encoded and decoded in process on the bus's schedule."""

    def __init__(self, dbc: Dbc) -> None:
        self.period_ns = dbc.control_period_ns  # the link is called once per control step
        plant_sends = {m.name for m in dbc.sent_by("PLANT")}
        # in the order the plant sends them: torques, then the speeds that trigger the ECU
        self._plant_tx = {name: Encoder(dbc, name) for name in CONTROL_MESSAGES
                          if name in plant_sends}
        self._ecu_tx = Encoder(dbc, "ECU_Command")
        self._ecu_rx: Receiving = Decoder(dbc, "ECU")
        self._plant_rx: Receiving = Decoder(dbc, "PLANT")
        self._seen_by_ecu: dict[str, float] = {}
        self._seen_by_plant: dict[str, float] = {}

    @classmethod
    def from_default_dbc(cls, **options: Any) -> Self:
        """The link (or a subclass, given its options) on the shipped DBC."""
        return cls(load_dbc(), **options)

    def plant_to_ecu(self, measurements: Mapping[str, float], step: int) -> dict[str, float]:
        now_ns = step * self.period_ns
        for encoder in self._plant_tx.values():
            frame = encoder.encode(measurements, step=step)  # the encoder wraps it
            decoded = self._ecu_rx.decode(frame, now_ns)
            if decoded is not None:
                self._seen_by_ecu.update(decoded)
        return dict(self._seen_by_ecu)

    def ecu_to_plant(self, commands: Mapping[str, float], step: int) -> dict[str, float]:
        frame = self._ecu_tx.encode(commands, step=step)
        decoded = self._plant_rx.decode(frame, step * self.period_ns)
        if decoded is not None:
            self._seen_by_plant.update(decoded)
        return dict(self._seen_by_plant)
