"""Guarded calibration: 0x2E writes queued here, applied by the control loop at its next step.

The server checks a write (`write`): refused with NRC 0x22 conditionsNotCorrect while the
clutch slips (a gain must not change in the middle of an engagement), NRC 0x31
requestOutOfRange outside the DID's limits or when a range's minimum would pass its maximum.
A write that passes is queued. The loop calls `apply_pending()` at the start of its next step:
the node's `apply` callback receives the changes by name and puts them into the controllers,
and only then do reads (0x22) show the new values. The writes live in RAM, as a real ECU's do
without a flash routine: `restore()` (ECUReset) returns to the configured values.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence

from ecu_node.diag.nrc import Nrc, Refused
from hevhil.errors import ConfigError
from hevhil.protocol.uds.catalog import ORDERED_PAIRS, Did

Apply = Callable[[Mapping[str, float]], None]


class Calibration:
    """The writable parameters: in effect, and queued for the next control step."""

    def __init__(self, writable: Sequence[Did], initial: Mapping[str, float],
                 apply: Apply) -> None:
        self.dids = {did.name: did for did in writable}
        missing = sorted(set(self.dids) - set(initial))
        unknown = sorted(set(initial) - set(self.dids))
        if missing or unknown:
            raise ConfigError(f"calibration: initial values missing for {missing or 'none'}, "
                              f"unknown {unknown or 'none'} (expected {sorted(self.dids)})")
        self._initial = dict(initial)
        self._in_effect = dict(initial)
        self._pending: dict[str, float] = {}
        self._apply = apply
        self._lock = threading.Lock()
        self.applied = 0  # writes put into the controllers

    def value(self, name: str) -> float:
        """The value the controllers use now (what 0x22 reads)."""
        return self._in_effect[name]

    def write(self, did: Did, value: float, clutch_slipping: bool) -> None:
        """Queue `value` for `did`, or raise Refused."""
        if clutch_slipping:
            raise Refused(Nrc.CONDITIONS_NOT_CORRECT, "the clutch is slipping")
        assert did.limits is not None
        low, high = did.limits
        # The raw value is an integer count of the scale: compare with half a count of slack.
        if not low - did.scale / 2 <= value <= high + did.scale / 2:
            raise Refused(Nrc.REQUEST_OUT_OF_RANGE, f"{did.name}: {value:g} outside "
                          f"{low:g}..{high:g}")
        with self._lock:
            after = {**self._in_effect, **self._pending, did.name: value}
            for lower, upper in ORDERED_PAIRS:
                if lower in after and upper in after and after[lower] > after[upper]:
                    raise Refused(Nrc.REQUEST_OUT_OF_RANGE,
                                  f"{lower} {after[lower]:g} > {upper} {after[upper]:g}")
            self._pending[did.name] = value

    def apply_pending(self) -> dict[str, float]:
        """Give the queued writes to the controllers (the control loop, before its step)."""
        if not self._pending:
            return {}
        with self._lock:
            changes, self._pending = self._pending, {}
        self._apply(changes)
        with self._lock:
            self._in_effect.update(changes)
        self.applied += len(changes)
        return changes

    def restore(self) -> None:
        """ECUReset: drop the queue, back to the configured values."""
        with self._lock:
            self._pending = {}
            self._in_effect = dict(self._initial)
