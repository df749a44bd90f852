"""Fault memory: a DTC status byte per fault, snapshots of the first and latest failure.

The node reports each monitor's result, as often as it runs it:
`memory.report(code, failed, context)`. The status bits follow ISO 14229-1 (D.2):

- a failed result sets testFailed, testFailedThisOperationCycle, pendingDTC, confirmedDTC and
  testFailedSinceLastClear, and clears the two "not completed" bits; a passed result clears
  testFailed and the "not completed" bits. The node's monitors already debounce (a timeout is
  3 missing cycles), so one failed result confirms the DTC;
- each failure that follows a pass (or a clear) counts one occurrence and stores the snapshot
  "latest"; the first since the last clear also stores "first";
- `new_operation_cycle()` (the ECU logic restarted: ECUReset) clears pendingDTC of a DTC that
  was tested and did not fail in the cycle that ends, then starts the new cycle;
- `clear()` (0x14) sets every status to 0x50 and drops snapshots and counters.

Who wants to hear of a DTC once sets `on_confirmed(definition, snapshot)` (a DTC confirmed:
its first failure since the last clear) and `on_cleared(definitions)` (a 0x14 cleared DTCs
that had failed since the last clear); both are called outside the lock, in the thread that
reported or cleared (the node's loop: it runs the monitors and polls the server).

confirmedDTC does not age out, and no DTC asks for the warning lamp (bit 7 is not
supported). The memory outlives the ECU logic: the node keeps one for the process, so DTCs are
kept across an ECUReset. It is written by the control loop and read by the diagnostic thread,
so it holds a lock; a report that changes nothing (a passed test that passed before) takes a
path without it, since the loop makes one report per monitor per step.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from hevhil.protocol.uds import dtcs as d
from hevhil.protocol.uds.catalog import MESSAGE_NONE

_ON_FAIL = (d.TEST_FAILED | d.TEST_FAILED_THIS_OPERATION_CYCLE | d.PENDING | d.CONFIRMED
            | d.TEST_FAILED_SINCE_LAST_CLEAR)
_NOT_COMPLETED = d.TEST_NOT_COMPLETED_SINCE_LAST_CLEAR | d.TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE
MAX_OCCURRENCES = 255


@dataclass(frozen=True, slots=True)
class FaultContext:
    """What the loop knows when it runs its monitors: the snapshot of a failure."""

    time_s: float
    mode: int
    vehicle_speed_kmh: float


@dataclass(frozen=True, slots=True)
class Snapshot:
    time_s: float
    mode: int
    vehicle_speed_kmh: float
    message_id: int  # MESSAGE_NONE when no message is concerned


@dataclass
class _Entry:
    definition: d.DtcDef
    status: int = d.STATUS_AFTER_CLEAR
    occurrences: int = 0
    first: Snapshot | None = None
    latest: Snapshot | None = None


def _after(status: int, failed: bool) -> int:
    return (status | _ON_FAIL) & ~_NOT_COMPLETED if failed \
        else status & ~(d.TEST_FAILED | _NOT_COMPLETED)


class FaultMemory:
    """The DTCs of one table; `report` from the control loop, the rest from the server."""

    def __init__(self, table: Sequence[d.DtcDef]) -> None:
        self._entries = {dtc.code: _Entry(dtc) for dtc in table}
        if len(self._entries) != len(table):
            raise ValueError("fault memory: two DTCs share a code")
        self._lock = threading.Lock()
        self.on_confirmed: Callable[[d.DtcDef, Snapshot], None] | None = None
        self.on_cleared: Callable[[list[d.DtcDef]], None] | None = None

    @property
    def codes(self) -> tuple[int, ...]:
        return tuple(self._entries)

    def definition(self, code: int) -> d.DtcDef:
        return self._entries[code].definition

    def report(self, code: int, failed: bool, context: FaultContext,
               message_id: int | None = None) -> None:
        """One test result of DTC `code` (KeyError if the table has none)."""
        entry = self._entries[code]
        if _after(entry.status, failed) == entry.status and not (
                failed and not entry.status & d.TEST_FAILED):
            return  # nothing changes: no lock on the control loop's common path
        with self._lock:
            new_failure = failed and not entry.status & d.TEST_FAILED
            confirmed = failed and not entry.status & d.CONFIRMED
            entry.status = _after(entry.status, failed)
            if not new_failure:
                return
            concerned = message_id if message_id is not None else entry.definition.message_id
            snapshot = Snapshot(context.time_s, context.mode, context.vehicle_speed_kmh,
                                MESSAGE_NONE if concerned is None else concerned)
            entry.occurrences = min(entry.occurrences + 1, MAX_OCCURRENCES)
            entry.latest = snapshot
            if entry.first is None:
                entry.first = snapshot
        if confirmed and self.on_confirmed is not None:
            self.on_confirmed(entry.definition, snapshot)

    def new_operation_cycle(self) -> None:
        with self._lock:
            for entry in self._entries.values():
                status = entry.status
                if not status & (d.TEST_FAILED_THIS_OPERATION_CYCLE
                                 | d.TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE):
                    status &= ~d.PENDING  # tested, and passed all the cycle long
                status &= ~d.TEST_FAILED_THIS_OPERATION_CYCLE
                entry.status = status | d.TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE

    def clear(self, group: int = d.ALL_DTCS) -> bool:
        """Clear every DTC, or the one DTC `group`; False if `group` is neither."""
        if group != d.ALL_DTCS and group not in self._entries:
            return False
        cleared = []
        with self._lock:
            for code, entry in self._entries.items():
                if group in (d.ALL_DTCS, code):
                    if entry.status & d.TEST_FAILED_SINCE_LAST_CLEAR:
                        cleared.append(entry.definition)
                    entry.status, entry.occurrences = d.STATUS_AFTER_CLEAR, 0
                    entry.first = entry.latest = None
        if cleared and self.on_cleared is not None:
            self.on_cleared(cleared)
        return True

    def status(self, code: int) -> int:
        return self._entries[code].status & d.AVAILABILITY_MASK

    def matching(self, mask: int) -> list[tuple[int, int]]:
        """(code, status) of each DTC with a status bit in `mask`, in table order."""
        with self._lock:
            statuses = [(code, e.status & d.AVAILABILITY_MASK)
                        for code, e in self._entries.items()]
        return [(code, status) for code, status in statuses if status & mask]

    def snapshots(self, code: int) -> dict[int, Snapshot]:
        """The stored snapshot records of `code` by record number (none before a failure)."""
        with self._lock:
            entry = self._entries[code]
            records = {d.SNAPSHOT_FIRST: entry.first, d.SNAPSHOT_LATEST: entry.latest}
        return {number: snap for number, snap in records.items() if snap is not None}

    def occurrences(self, code: int) -> int:
        return self._entries[code].occurrences
