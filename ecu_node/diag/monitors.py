"""The ECU's fault monitors: the node's health figures of one step turned into DTC reports.

The node calls `FaultMonitors.update(...)` once per control step (or less often: every input is
a running total or a present state, so nothing between two calls is missed) with plain figures
it already keeps: per received message whether it is timed out and its running CRC and counter
error totals, whether it is in its safe state, the DBC identity verdict and its overrun total.

- timeout: failed while the message is timed out, or if it timed out since the last call;
- CRC, counter: failed in a call where the total grew since the last call, passed otherwise;
- DBC mismatch: tested only once a peer heartbeat was judged (None before);
- safe state: failed while the ECU is in its safe state after it had valid data, or if it
  entered it since the last call (waiting for the plant at start-up is not a fault);
- overruns: failed as soon as a window of `window_steps` steps holds more than `threshold`
  overruns, passed at the end of a window that did not.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from ecu_node.diag.fault_memory import FaultContext, FaultMemory
from hevhil.protocol.uds import dtcs

OVERRUN_THRESHOLD = 5  # 1 % of a 1 s window of 2 ms steps
WINDOW_STEPS = 500


@dataclass(frozen=True, slots=True)
class MessageHealth:
    """One received message's state as the receiver keeps it."""

    timed_out: bool
    timeouts: int  # running total
    crc_errors: int  # running total
    counter_errors: int  # running total: repeated and out-of-sequence counters


class FaultMonitors:
    """Reports into `memory` the DTCs of `table` from the node's health figures."""

    def __init__(self, memory: FaultMemory, table: Sequence[dtcs.DtcDef],
                 threshold: int = OVERRUN_THRESHOLD, window_steps: int = WINDOW_STEPS) -> None:
        self.memory = memory
        self.codes = {dtc.name: dtc.code for dtc in table}
        self.threshold, self.window_steps = threshold, window_steps
        self._totals: dict[str, tuple[int, int, int]] = {}
        self._safe_entries: int | None = None
        self._window: int | None = None
        self._window_start = 0  # overrun total when the window began

    def update(self, context: FaultContext, messages: Mapping[str, MessageHealth],
               safe_state: bool, safe_entries: int, dbc_mismatch: bool | None, overruns: int,
               step: int, invalid_message: int | None = None) -> None:
        """One call's figures; `invalid_message` is the CAN ID that put the ECU in its safe
        state, for the snapshot."""
        report = self.memory.report
        for name, health in messages.items():
            now = (health.timeouts, health.crc_errors, health.counter_errors)
            timeouts, crc, counter = self._totals.get(name, now)
            report(self.codes[f"{name}.timeout"], health.timed_out or now[0] > timeouts,
                   context)
            report(self.codes[f"{name}.crc"], now[1] > crc, context)
            report(self.codes[f"{name}.counter"], now[2] > counter, context)
            self._totals[name] = now
        if dbc_mismatch is not None:
            report(self.codes["dbc_mismatch"], dbc_mismatch, context)
        entered = self._safe_entries is not None and safe_entries > self._safe_entries
        self._safe_entries = safe_entries
        report(self.codes["safe_state"], safe_state or entered, context, invalid_message)
        self._overruns(context, overruns, step)

    def _overruns(self, context: FaultContext, overruns: int, step: int) -> None:
        window = step // self.window_steps
        if self._window is None:
            self._window, self._window_start = window, overruns
        code = self.codes["loop_overruns"]
        if window != self._window:  # the window that ended did not fail (else reported then)
            if overruns - self._window_start <= self.threshold:
                self.memory.report(code, False, context)
            self._window, self._window_start = window, overruns
        elif overruns - self._window_start > self.threshold:
            self.memory.report(code, True, context)
