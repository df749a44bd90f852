"""What stands between the plant and the ECU when both run in one process.

`Link` sends every value through the DBC's encode/decode (scaling, ranges,
E2E counter and CRC) on the bus's schedule, so the in-process run sees exactly
what a lockstep run over CAN sees. `DirectLink` hands the dicts over unchanged
(no quantisation), for physics checks.
"""

from __future__ import annotations

from collections.abc import Mapping

from hevhil.codec import Decoder, Encoder
from hevhil.dbc import CONTROL_MESSAGES, Dbc, load_dbc


class DirectLink:
    """No bus: the ECU sees the plant's values unquantised, and vice versa."""

    def plant_to_ecu(self, measurements: Mapping[str, float], step: int) -> dict:
        return dict(measurements)

    def ecu_to_plant(self, commands: Mapping[str, float], step: int) -> dict:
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
        self._ecu_rx = Decoder(dbc, "ECU")
        self._plant_rx = Decoder(dbc, "PLANT")
        self._seen_by_ecu: dict = {}
        self._seen_by_plant: dict = {}

    @classmethod
    def from_default_dbc(cls) -> Link:
        return cls(load_dbc())

    def plant_to_ecu(self, measurements: Mapping[str, float], step: int) -> dict:
        now_ns = step * self.period_ns
        for encoder in self._plant_tx.values():
            frame = encoder.encode(measurements, step=step)  # the encoder wraps it
            decoded = self._ecu_rx.decode(frame, now_ns)
            if decoded is not None:
                self._seen_by_ecu.update(decoded)
        return dict(self._seen_by_ecu)

    def ecu_to_plant(self, commands: Mapping[str, float], step: int) -> dict:
        frame = self._ecu_tx.encode(commands, step=step)
        decoded = self._plant_rx.decode(frame, step * self.period_ns)
        if decoded is not None:
            self._seen_by_plant.update(decoded)
        return dict(self._seen_by_plant)
