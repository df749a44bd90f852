"""Per-message receiver state in the manner of opendbc's CAN parser and AUTOSAR E2E profile 2.

One `MessageState` per received message keeps the last good time (integer ns, passed in, so
tests are deterministic), the last alive counter, a good-frame streak and counters by kind.
`valid(now_ns)` is the one flag that gates the consumer:

- counter check (modulo the DBC's counter range, 16 for its 4-bit AliveCounter): delta 1 is
  OK; 2..max_delta is LOST (frames missing, data still used); 0 is REPEATED (not used, and it
  does not refresh the timeout, so a stuck counter ends in a timeout); a larger jump, or a
  step backwards, is WRONGSEQUENCE (not used; the counter is re-synchronised to it and the
  message must recover).
- timeout: no used frame for `timeout_cycles` cycle times. Before the first frame the node
  allows `startup_cycles` cycle times (peers start at different moments) before calling it a
  timeout; it is not valid meanwhile either.
- recovery: after a timeout or WRONGSEQUENCE, valid again only after `recovery_frames`
  consecutive used frames. A frame rejected for CRC, DLC or range breaks that streak but on its
  own does not invalidate fresh data: the last good value is held and the timeout decides.
  At start-up the first good frame is enough (there is nothing to recover from).

For whoever watches the state (the node runtime's event watch, `hevhil.runtime.watch`):
`received` counts every frame judged, `incidents` grows with every rejected or unused frame,
timeout and recovery (so a watch polled every step compares one number), `fault` names the
fault a message is recovering from, and `last_gap_ns` is the silence the last used frame ended.
"""

from __future__ import annotations

import enum
from collections import Counter
from dataclasses import dataclass, field

TIMEOUT_CYCLES = 3  # no used frame for this many cycle times: a timeout (and the plant's hold)


class CounterCheck(enum.Enum):
    """Outcome of one alive-counter check (AUTOSAR E2E P2 status names)."""

    INITIAL = "initial"  # first frame ever: nothing to compare with
    OK = "ok"
    LOST = "lost"  # OKSOMELOST: delta 2..max_delta
    REPEATED = "repeated"
    WRONG_SEQUENCE = "wrong_sequence"

    @property
    def used(self) -> bool:
        """Whether the frame's data may be used."""
        return self in (CounterCheck.INITIAL, CounterCheck.OK, CounterCheck.LOST)


@dataclass
class MessageState:
    """Receive state of one message; every method takes the current monotonic time in ns."""

    name: str
    cycle_ns: int
    counter_modulo: int
    start_ns: int = 0
    timeout_cycles: int = TIMEOUT_CYCLES
    startup_cycles: int = 10
    recovery_frames: int = 3
    # Up to timeout_cycles - 1 missing frames keep the gap shorter than the timeout: still usable.
    max_delta: int = 3
    counts: Counter[str] = field(default_factory=Counter)
    last_counter: int | None = None
    last_good_ns: int | None = None
    max_gap_ns: int = 0
    last_gap_ns: int = 0
    received: int = 0  # frames judged: used, unused or rejected
    incidents: int = 0  # grows with each rejected or unused frame, timeout and recovery
    fault: str | None = None  # "timeout" or "wrong_sequence" while not valid because of it
    _streak: int = 0
    _faulted: bool = False  # a timeout or WRONGSEQUENCE happened and recovery is pending
    _timed_out: bool = False

    @property
    def timeout_ns(self) -> int:
        return self.timeout_cycles * self.cycle_ns

    def on_frame(self, counter: int, now_ns: int) -> CounterCheck:
        """Check a CRC-correct, well-formed frame's counter; update state. Returns the outcome."""
        self._check_timeout(now_ns)
        self.received += 1
        outcome = self._compare(counter)
        self.counts[outcome.value] += 1
        if not outcome.used:
            self.incidents += 1
        if outcome is CounterCheck.LOST and self.last_counter is not None:
            self.counts["frames_lost"] += (counter - self.last_counter) % self.counter_modulo - 1
        if outcome is not CounterCheck.REPEATED:
            self.last_counter = counter
        if outcome is CounterCheck.WRONG_SEQUENCE:
            self._fault("wrong_sequence")
        elif outcome.used:
            self._accept(now_ns)
        return outcome

    def on_reject(self, kind: str, now_ns: int) -> None:
        """A frame of this message failed a check (crc, dlc, range, value_table)."""
        self._check_timeout(now_ns)
        self.received += 1
        self.incidents += 1
        self.counts[kind] += 1
        self._streak = 0

    def valid(self, now_ns: int) -> bool:
        """Fresh data, and recovered from any fault: the consumer may actuate on it."""
        self._check_timeout(now_ns)
        return self.last_good_ns is not None and not self._faulted and not self._timed_out

    def timed_out(self, now_ns: int) -> bool:
        """No used frame for the timeout (or none since start-up's allowance) at `now_ns`."""
        self._check_timeout(now_ns)
        return self._timed_out

    def age_ns(self, now_ns: int) -> int | None:
        """Time since the last used frame, or None before the first."""
        return None if self.last_good_ns is None else now_ns - self.last_good_ns

    def summary(self, now_ns: int) -> dict[str, object]:
        """Counters and state for reports (JSON-friendly)."""
        return {"valid": self.valid(now_ns), "max_gap_ms": self.max_gap_ns / 1e6,
                "received": self.received, **dict(sorted(self.counts.items()))}

    def _compare(self, counter: int) -> CounterCheck:
        if self.last_counter is None:
            return CounterCheck.INITIAL
        delta = (counter - self.last_counter) % self.counter_modulo
        if delta == 0:
            return CounterCheck.REPEATED
        if delta == 1:
            return CounterCheck.OK
        if delta <= self.max_delta:
            return CounterCheck.LOST
        return CounterCheck.WRONG_SEQUENCE

    def _accept(self, now_ns: int) -> None:
        if self.last_good_ns is not None:
            self.last_gap_ns = now_ns - self.last_good_ns
            self.max_gap_ns = max(self.max_gap_ns, self.last_gap_ns)
        self.last_good_ns = now_ns
        self._timed_out = False
        self._streak += 1
        if self._faulted and self._streak >= self.recovery_frames:
            self._faulted, self.fault = False, None
            self.counts["recovered"] += 1
            self.incidents += 1

    def _fault(self, kind: str) -> None:
        self.counts["wrong_sequence_fault" if kind == "wrong_sequence" else kind] += 1
        self._faulted, self.fault = True, kind
        self.incidents += 1
        self._streak = 0

    def _check_timeout(self, now_ns: int) -> None:
        """Declare a timeout once, when the silence first exceeds the limit."""
        if self._timed_out:
            return
        if self.last_good_ns is None:
            if now_ns - self.start_ns > self.startup_cycles * self.cycle_ns:
                self._timed_out = True
                self._fault("timeout")
            return
        if now_ns - self.last_good_ns > self.timeout_ns:
            self._timed_out = True
            self._fault("timeout")
