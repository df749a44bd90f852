"""What a node's receiver states tell as events: timeouts, recoveries, the peer, bursts.

`ReceiveWatch.poll(now_ns, t_s)` looks at a Decoder's per-message states (the receiver time
and the simulated time passed in, so tests drive it with made-up times) and emits on the
node's `Events`:

- a message that times out, and that is valid again (RX_TIMEOUT, RX_RECOVERED);
- the peer's heartbeat timing out and coming back: the peer lost and back (PEER_LOST,
  PEER_BACK);
- rejected or unused frames (CRC, DLC, range, value table, repeated or out-of-sequence
  counters), and frames that are no message of ours, one event per burst (`Burst`).

Messages the node's guard gates actuation on (`gated`) have their loss told by the guard's
safe-state event, which names the message and the cause; the watch only counts their
rejects. Each poll compares one number per message (`MessageState.incidents`) unless the
message's validity changed, so a poll every control step costs next to nothing.

`Burst` is pure: counts come in with their time; a burst is told once no more came for
`quiet_ns`, or every `longest_ns` while it goes on (a flood gives a line a second, not one per
frame). The overrun bursts of a node's loop use it too.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field

from hevhil.protocol.receiver import MessageState
from hevhil.runtime.events import Events, Kind

QUIET_NS = 250_000_000  # a burst ends once this long passed without another
LONGEST_NS = 1_000_000_000  # a burst that goes on is told this often
REJECTS = ("crc", "dlc", "range", "value_table", "repeated", "wrong_sequence")
CONDITION = {"crc": "crc", "repeated": "counter", "wrong_sequence": "counter"}  # DTC names
NOT_OURS = "other frames"  # the subject of frames that are no message this node receives


def timed_out(state: MessageState, now_ns: int, t_s: float | None) -> str:
    """'timed out (3 cycles, last valid at 7.998 s)': the last valid frame in simulated time
    (without one, a listener's: how long ago)."""
    age_s = (now_ns - (state.last_good_ns if state.last_good_ns is not None else now_ns)) / 1e9
    if t_s is None:
        return f"timed out ({state.timeout_cycles} cycles, no valid frame for {age_s:.3f} s)"
    return f"timed out ({state.timeout_cycles} cycles, last valid at {t_s - age_s:.3f} s)"


@dataclass(frozen=True)
class BurstReport:
    counts: Counter[str]
    first_s: float | None
    last_s: float | None
    ended: bool  # False: still going on when told
    span_ns: int = 0

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def kinds(self) -> str:
        return ", ".join(f"{kind} {n}" for kind, n in sorted(self.counts.items()))

    def since(self) -> str:
        """'since t=5.120 s' ('at' for one frame); without a simulated time 'in 0.200 s'."""
        if self.first_s is None:
            return f"in {self.span_ns / 1e9:.3f} s" if self.total > 1 else "once"
        return f"{'since' if self.total > 1 else 'at'} t={self.first_s:.3f} s"


@dataclass
class Burst:
    """Counts that come in bursts; `due` says when one is to be told."""

    quiet_ns: int = QUIET_NS
    longest_ns: int = LONGEST_NS
    _counts: Counter[str] = field(default_factory=Counter)
    _first: tuple[int, float | None] | None = None  # (ns, s) of the burst's first count
    _last: tuple[int, float | None] = (0, 0.0)

    def add(self, counts: Mapping[str, int], now_ns: int, t_s: float | None) -> None:
        added = {k: n for k, n in counts.items() if n > 0}
        if not added:
            return
        self._counts.update(added)
        if self._first is None:
            self._first = (now_ns, t_s)
        self._last = (now_ns, t_s)

    def due(self, now_ns: int) -> BurstReport | None:
        """The burst to tell now, if one is: over (quiet long enough) or going on too long."""
        if self._first is None:
            return None
        ended = now_ns - self._last[0] >= self.quiet_ns
        if not ended and now_ns - self._first[0] < self.longest_ns:
            return None
        report = BurstReport(self._counts, self._first[1], self._last[1], ended,
                             self._last[0] - self._first[0])
        self._counts, self._first = Counter(), None
        return report


@dataclass
class _Watched:
    name: str
    state: MessageState
    role: str  # "data", "gated" or "heartbeat"
    incidents: int = 0
    valid: bool = False
    seen_valid: bool = False
    invalid_since_ns: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    burst: Burst = field(default_factory=Burst)


class ReceiveWatch:
    """Events from one node's receiver states (see the module docstring).

    `peer`, `heartbeat`: the peer's name and its heartbeat message; `gated`: messages whose
    loss the node's guard tells; `actions`: what the node does when a message times out;
    `ignored`: the decoder's counts of frames that are no message of ours."""

    def __init__(self, states: Mapping[str, MessageState], events: Events, *, peer: str,
                 heartbeat: str, gated: Collection[str] = (),
                 actions: Mapping[str, str] | None = None,
                 ignored: Counter[str] | None = None, peer_lost_action: str = "") -> None:
        self.events, self.peer, self.peer_lost_action = events, peer, peer_lost_action
        self.actions = dict(actions or {})
        self._watched = [_Watched(name, state, "heartbeat" if name == heartbeat else
                                  "gated" if name in gated else "data")
                         for name, state in states.items()]
        self._ignored = ignored if ignored is not None else Counter()
        self._ignored_seen: dict[str, int] = {}
        self._ignored_burst = Burst()

    def poll(self, now_ns: int, t_s: float | None) -> None:
        """Judge every message at receiver time `now_ns` (simulated time `t_s`, None for a
        listener that has none)."""
        for w in self._watched:
            valid = w.state.valid(now_ns)
            if w.state.incidents != w.incidents:
                w.incidents = w.state.incidents
                w.burst.add(self._new_rejects(w), now_ns, t_s)
            if valid != w.valid:
                self._changed(w, valid, now_ns, t_s)
            self._tell(w.name, w.burst, now_ns, t_s)
        self._poll_ignored(now_ns, t_s)

    def _new_rejects(self, w: _Watched) -> dict[str, int]:
        counts = w.state.counts
        new = {kind: counts[kind] - w.counts.get(kind, 0) for kind in REJECTS}
        w.counts = {kind: counts[kind] for kind in REJECTS}
        return new

    def _changed(self, w: _Watched, valid: bool, now_ns: int, t_s: float | None) -> None:
        w.valid = valid
        state = w.state
        if not valid:
            w.invalid_since_ns = now_ns
            if w.seen_valid and state.fault == "timeout" and w.role != "gated":
                self._timed_out(w, now_ns, t_s)
            return
        first, w.seen_valid = not w.seen_valid, True
        if first or w.role == "gated":
            return
        gap = (now_ns - w.invalid_since_ns) / 1e9
        condition = (f"{w.name}.timeout",)
        if w.role == "heartbeat":
            self.events.emit(Kind.PEER_BACK, self.peer, f"back: {w.name} valid again after "
                             f"{gap:.3f} s", t_s=t_s, conditions=condition, failed=False)
        else:
            self.events.emit(Kind.RX_RECOVERED, w.name,
                             f"valid again after {gap:.3f} s ({state.recovery_frames} good "
                             "frames in a row)", t_s=t_s, conditions=condition, failed=False)

    def _timed_out(self, w: _Watched, now_ns: int, t_s: float | None) -> None:
        state = w.state
        cause = timed_out(state, now_ns, t_s)
        condition = (f"{w.name}.timeout",)
        if w.role == "heartbeat":
            self.events.emit(Kind.PEER_LOST, self.peer, f"lost: {w.name} {cause}",
                             self.peer_lost_action, t_s=t_s, conditions=condition, failed=True)
        else:
            self.events.emit(Kind.RX_TIMEOUT, w.name, cause, self.actions.get(w.name, ""),
                             t_s=t_s, conditions=condition, failed=True)

    def _tell(self, subject: str, burst: Burst, now_ns: int, t_s: float | None) -> None:
        report = burst.due(now_ns)
        if report is None:
            return
        conditions = tuple(sorted({f"{subject}.{CONDITION[k]}" for k in report.counts
                                   if k in CONDITION}))
        plural = "s" if report.total > 1 else ""
        going = "" if report.ended else ", still coming"
        self.events.emit(Kind.REJECTED, subject,
                         f"{report.total} frame{plural} rejected {report.since()} "
                         f"({report.kinds()}{going})",
                         "ignored" if subject == NOT_OURS else "ignored, the last valid "
                         "values held",
                         t_s=t_s, conditions=conditions, failed=True, ended=report.ended,
                         counts=dict(report.counts))

    def _poll_ignored(self, now_ns: int, t_s: float | None) -> None:
        if self._ignored:
            new = {k: n - self._ignored_seen.get(k, 0) for k, n in self._ignored.items()
                   if k != "own_frame"}
            self._ignored_seen = dict(self._ignored)
            self._ignored_burst.add(new, now_ns, t_s)
        self._tell(NOT_OURS, self._ignored_burst, now_ns, t_s)


class OverrunWatch:
    """A loop's overruns as events: one per burst (`Burst`), the count and the lateness."""

    def __init__(self, events: Events, action: str) -> None:
        self.events, self.action = events, action
        self._seen = 0
        self._burst = Burst()

    def poll(self, overruns: int, now_ns: int, t_s: float) -> None:
        """`overruns`: the loop's running total, at receiver time `now_ns`."""
        if overruns != self._seen:
            self._burst.add({"overruns": overruns - self._seen}, now_ns, t_s)
            self._seen = overruns
        report = self._burst.due(now_ns)
        if report is None:
            return
        n = report.total
        going = "" if report.ended else ", still coming"
        self.events.emit(Kind.OVERRUNS, "loop",
                         f"{n} step{'s' if n > 1 else ''} a period or more late "
                         f"{report.since()}{going}", self.action, t_s=t_s,
                         conditions=("loop_overruns",), failed=True, ended=report.ended,
                         overruns=n)
