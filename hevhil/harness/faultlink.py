"""A `Link` whose frames are late by whole control steps and sometimes lost.

The faults sit exactly where a real bus puts them: between the sender's encoder
and the receiver's decoder. Each encoded frame is kept back for `delay_steps`
control steps (the DBC's control period, at which the link is called) and
then decoded with the arrival time, so the receiver's E2E counter and timeout
checks see what a late frame on CAN would give them. A lost frame is never
decoded: the receiver keeps its last good values and its counter check counts
the gap, as the real decoder does.

The delay is one-way and applies to both directions (PLANT_* frames to the
ECU and ECU_Command to the plant), so the loop's added round trip is twice it.
Loss is drawn per frame with a seeded generator, one per direction, so a run
is reproducible on any worker.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import can
import numpy as np

from hevhil.harness.link import Link
from hevhil.protocol.codec import Decoder
from hevhil.protocol.dbc import Dbc


def delay_steps(delay_ms: float, period_ns: int) -> int:
    """One-way delay [ms] as whole control steps of `period_ns` (round half up: with 2 ms
    steps, 1 ms -> 1 step)."""
    if delay_ms < 0:
        raise ValueError(f"delay_ms must be >= 0, got {delay_ms!r}")
    return int(delay_ms / (period_ns / 1e6) + 0.5)


class FaultyChannel:
    """Stands in for a `Decoder`: delays and drops frames on their way to it.

    `decode(frame, now_ns)` takes the frame just sent at `now_ns` and returns the
    merged values of every frame due at `now_ns` (None if none arrived), which is
    what `Link` folds into the receiver's view.
    """

    def __init__(self, decoder: Decoder, delay_ns: int, loss: float,
                 rng: np.random.Generator) -> None:
        if not 0.0 <= loss <= 1.0:
            raise ValueError(f"loss must be a share between 0 and 1, got {loss!r}")
        self.decoder = decoder
        self.delay_ns = delay_ns
        self.loss = loss
        self.sent = 0
        self.dropped = 0
        self._rng = rng
        self._in_flight: deque[tuple[int, can.Message]] = deque()

    def decode(self, frame: can.Message, now_ns: int) -> dict[str, float] | None:
        self.sent += 1
        # loss == 0 draws nothing, so a fault-free link consumes no random numbers
        if self.loss > 0.0 and self._rng.random() < self.loss:
            self.dropped += 1
        else:
            self._in_flight.append((now_ns + self.delay_ns, frame))
        arrived: dict[str, float] = {}
        got_any = False
        while self._in_flight and self._in_flight[0][0] <= now_ns:
            _, due = self._in_flight.popleft()
            values = self.decoder.decode(due, now_ns)
            if values is not None:
                arrived.update(values)
                got_any = True
        return arrived if got_any else None


class FaultLink(Link):
    """`Link` with a one-way delay of whole control steps and a frame-loss share."""

    def __init__(self, dbc: Dbc, *, delay_ms: float = 0.0, loss: float = 0.0,
                 seed: int | Sequence[int] = 0) -> None:
        super().__init__(dbc)
        self.delay_ms = delay_ms
        self.delay_steps = delay_steps(delay_ms, self.period_ns)
        delay_ns = self.delay_steps * self.period_ns
        to_ecu, to_plant = np.random.SeedSequence(seed).spawn(2)
        # Link decodes through these two attributes; the channels wrap its decoders
        self._channels = (
            FaultyChannel(Decoder(dbc, "ECU"), delay_ns, loss, np.random.default_rng(to_ecu)),
            FaultyChannel(Decoder(dbc, "PLANT"), delay_ns, loss,
                          np.random.default_rng(to_plant)))
        self._ecu_rx, self._plant_rx = self._channels

    @property
    def applied_delay_ms(self) -> float:
        return self.delay_steps * self.period_ns / 1e6

    def counts(self) -> dict[str, int]:
        """Frames sent and dropped per direction (for the sweep's table)."""
        return {"frames_sent": sum(c.sent for c in self._channels),
                "frames_dropped": sum(c.dropped for c in self._channels)}
