"""A node's events: the one stream on which everything that goes wrong, or right again, is told.

An `Event` is one happening on the bench: a safe state entered or left, a receive timeout and
its recovery, the peer lost and back, a DBC mismatch, a restart and a re-synchronisation, a
burst of rejected frames, a send outage, a burst of loop overruns, the run stopping. It
carries the simulated time and the wall time, what it concerns (`subject`: a message or a
peer), its `cause` and what the node does about it (`action`), in words, and the fault
conditions it reports (`conditions`), named as the ECU's DTC table names them
(`hevhil.protocol.uds.dtcs.dtc_table`: "PLANT_Speeds.timeout", "PLANT_Speeds.crc",
"PLANT_Speeds.counter", "dbc_mismatch", "safe_state", "loop_overruns"), with the test result:

- `failed` True: the condition failed (and still fails, unless `ended`: a burst told once it
  was over has failed and passes again); False: it passes again; None: no test result.

`Events` is one node's stream: `emit(...)` stamps both times (clocks injected, so tests need
no sleep) and hands the event to every subscribed sink, in order. A sink is any callable
taking an Event. Each node subscribes a `ConsoleSink` (one line per event as it happens: a
warning for a failure, info otherwise) and an `EventLog` (the summary's list, bounded); a DTC
memory subscribes the same way, mapping `conditions` to its codes.
"""

from __future__ import annotations

import datetime
import enum
import logging
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

MAX_KEPT = 2000  # events kept for the summary; beyond, only counted (an hour's soak: ~10 a lap)


class Kind(enum.StrEnum):
    SAFE_STATE = "safe_state"
    SAFE_STATE_LEFT = "safe_state_left"
    RX_TIMEOUT = "rx_timeout"
    RX_RECOVERED = "rx_recovered"
    PEER_LOST = "peer_lost"
    PEER_BACK = "peer_back"
    DBC_MISMATCH = "dbc_mismatch"
    DBC_CONFIRMED = "dbc_confirmed"
    RESTART = "restart"
    SYNC_LOST = "sync_lost"
    RESYNC = "resync"
    REJECTED = "rejected_frames"
    SEND_OUTAGE = "send_outage"
    SEND_RESUMED = "send_resumed"
    OVERRUNS = "overruns"
    DTC_SET = "dtc_set"
    DTC_CLEARED = "dtc_cleared"
    STOPPED = "stopped"
    ENDED = "ended"


@dataclass(frozen=True)
class Event:
    """One happening, as a node saw it (see the module docstring for the fields)."""

    node: str
    kind: Kind
    t_s: float | None  # simulated time; None where the node has none yet
    wall_s: float  # UNIX time
    subject: str
    cause: str
    action: str = ""
    conditions: tuple[str, ...] = ()
    failed: bool | None = None
    ended: bool = False
    data: dict[str, Any] = field(default_factory=dict)

    def line(self) -> str:
        """`t=8.004 s (14:02:11.356) ECU_Command timed out (...): safe state, ...`"""
        when = "" if self.t_s is None else f"t={self.t_s:.3f} s "
        text = f"{when}({clock_time(self.wall_s)}) {self.subject} {self.cause}"
        return f"{text}: {self.action}" if self.action else text

    def as_dict(self) -> dict[str, Any]:
        wall = datetime.datetime.fromtimestamp(self.wall_s, datetime.UTC)
        return {"node": self.node, "kind": self.kind.value, "t_s": self.t_s,
                "wall_utc": wall.isoformat(timespec="milliseconds"), "subject": self.subject,
                "cause": self.cause, "action": self.action,
                "conditions": list(self.conditions), "failed": self.failed,
                "ended": self.ended, **({"data": self.data} if self.data else {})}


def clock_time(wall_s: float) -> str:
    """Local time of day to the millisecond: 14:02:11.356."""
    whole = int(wall_s)
    return f"{time.strftime('%H:%M:%S', time.localtime(whole))}.{int((wall_s - whole) * 1000):03d}"


EventSink = Callable[[Event], None]


class Events:
    """One node's event stream: `subscribe` sinks, `emit` events.

    `sim_time` gives the node's simulated time when an emitter does not pass one (a
    transmitter knows no time of its own); `wall` the wall clock. Both are injectable, and
    the node sets `sim_time` once its clock exists."""

    def __init__(self, node: str, sim_time: Callable[[], float | None] = lambda: None,
                 wall: Callable[[], float] = time.time) -> None:
        self.node = node
        self.sim_time = sim_time
        self.wall = wall
        self._sinks: list[EventSink] = []

    def subscribe(self, sink: EventSink) -> None:
        """Hand every event from now on to `sink` (after those subscribed before it)."""
        self._sinks.append(sink)

    def emit(self, kind: Kind, subject: str, cause: str, action: str = "", *,
             t_s: float | None = None, conditions: tuple[str, ...] = (),
             failed: bool | None = None, ended: bool = False, **data: Any) -> Event:
        event = Event(self.node, kind, self.sim_time() if t_s is None else t_s, self.wall(),
                      subject, cause, action, conditions, failed, ended, data)
        for sink in self._sinks:
            sink(event)
        return event


class ConsoleSink:
    """One console line per event: a warning when a condition failed, info otherwise (so `-q`
    still shows what went wrong)."""

    def __init__(self, logger: logging.Logger) -> None:
        self.logger = logger

    def __call__(self, event: Event) -> None:
        level = logging.WARNING if event.failed else logging.INFO
        self.logger.log(level, "%s", event.line())


class EventLog:
    """The events of a run for its summary: the first `limit` kept, every one counted."""

    def __init__(self, limit: int = MAX_KEPT) -> None:
        self.limit = limit
        self.events: list[Event] = []
        self.counts: Counter[str] = Counter()

    def __call__(self, event: Event) -> None:
        self.counts[event.kind.value] += 1
        if len(self.events) < self.limit:
            self.events.append(event)

    @property
    def dropped(self) -> int:
        return sum(self.counts.values()) - len(self.events)

    def summary(self) -> dict[str, Any]:
        return {"events": [e.as_dict() for e in self.events],
                "event_counts": dict(sorted(self.counts.items())),
                "events_not_kept": self.dropped}
