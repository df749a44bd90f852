"""What the dashboard knows about the bus, fed frame by frame, read as one JSON-ready view.

`ingest(msg)` is the hot path (~1.5 k frames/s in a realtime run, several times that in
lockstep): the frame is judged (`frames.FrameJudge`), its arrival booked for the message's
rate, and a frame that passed feeds the latest values, the flags and the plotted rows.
`view(now_ns)` (20 times a second) builds everything else: per message rate against the DBC
cycle time, age and error counts, each node's health, every signal's latest value as text,
the event feed and why the bus is silent, if it is. The feed is the nodes' events as the bus
shows them (`hevhil.analysis.bus_events`, the stream the monitor and the dump show too:
safe states set and cleared, messages and nodes gone and back, rejected frames), with the
drive mode, clutch and overrun changes beside them.

Times are the frames' own receive timestamps (wall clock, as `hevhil monitor` uses them);
`view` takes the wall-clock time to show. Tests feed frames with made-up timestamps.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence

import can
from cantools.database.can import Signal

from hevhil.analysis.bus_events import BusEvents
from hevhil.console import plural
from hevhil.protocol.dbc import Dbc
from hevhil.runtime.events import Event, Events
from hevhil.tools.dashboard.frames import FrameJudge
from hevhil.tools.dashboard.timeline import Timeline
from hevhil.tools.monitor.state import to_resolution

WINDOW_NS = 1_000_000_000  # rates over the last second
SILENCE_NS = 1_500_000_000  # this long without a frame: say why, and a new run follows
EVENTS = 200

# The flags the status frames carry (the nodes table shows which are raised; the feed has
# them from the bus events), and the states whose changes the feed shows beside the events.
FLAGS = (("PLANT_Status", "CommandTimeout"), ("PLANT_Status", "DbcMismatch"),
         ("ECU_Status", "PlantDataInvalid"), ("ECU_Status", "DbcMismatch"))
STATES = {("PLANT_Speeds", "ClutchState"): "clutch", ("ECU_Command", "DriveMode"): "drive mode",
          ("PLANT_Status", "Overruns"): "plant overruns", ("ECU_Status", "Overruns"):
          "ECU overruns"}


class LiveState:
    """Everything the page shows; `ingest` per frame, `view` per update."""

    def __init__(self, dbc: Dbc, start_ns: int, bus: str, run_hint: str,
                 drive_cycle: Sequence[Sequence[float]] | None = None) -> None:
        self.dbc, self.bus, self.run_hint = dbc, bus, run_hint
        # a run announced on another bus, in words (hevhil.canio.live_runs), or None
        self.elsewhere: Callable[[], str | None] = lambda: None
        # A new judge at each run's first frame: a listener has no start-up deadline (the
        # nodes' receivers count a peer that is late to start as a timeout), and the counters
        # on the page are this run's.
        self.judge = FrameJudge(dbc, start_ns)
        self._event_ns = start_ns
        self._stream = Events("bus", sim_time=lambda: self.timeline.t,
                              wall=lambda: self._event_ns / 1e9)
        self._stream.subscribe(self._feed)
        self.bus_events = BusEvents(dbc, self.judge.decoder, self._stream)
        self._safe_mode = dbc.code("DriveMode", "SAFE")
        self._judged = False
        self.timeline = Timeline(dbc, drive_cycle)
        self.start_ns = start_ns
        self.frames = 0
        self.bus_errors = 0
        self.last_ns: int | None = None
        self._read_ns = start_ns  # the wall-clock time the newest frame was read
        self.newest_s = 0.0  # receive time of the newest frame (for the latency figure)
        self.events: deque[dict] = deque(maxlen=EVENTS)
        self.latest: dict[str, dict[str, float]] = {}
        self.counts = dict.fromkeys(self.judge.messages, 0)
        self._arrivals: dict[str, deque[int]] = {m: deque() for m in self.judge.messages}
        # a rate needs a few cycles: a 1 s heartbeat is measured over 5 s
        self._windows = {m: max(WINDOW_NS, 5 * dbc.cycle_ns(m)) for m in self.judge.messages}
        self._all: deque[int] = deque()
        self._signals = {m.name: {s.name: s for s in m.signals} for m in dbc.db.messages}

    def ingest(self, msg: can.Message, fallback_ns: int = 0) -> None:
        """Book one received frame; `fallback_ns` for a bus that gives frames no timestamp."""
        now_ns = int(msg.timestamp * 1e9) if msg.timestamp else fallback_ns
        if self.last_ns is None or now_ns - self.last_ns > SILENCE_NS:
            self._new_run(now_ns)
        self._read_ns = fallback_ns or now_ns
        self.frames += 1
        self.last_ns, self.newest_s = now_ns, now_ns / 1e9
        _book(self._all, now_ns, WINDOW_NS)
        verdict = self.judge.judge(msg, now_ns)
        if verdict.message is None:
            return
        self.counts[verdict.message] += 1
        _book(self._arrivals[verdict.message], now_ns, self._windows[verdict.message])
        if verdict.values is not None:
            self.timeline.on_values(verdict.message, verdict.values, now_ns)
            self._event_ns = now_ns
            self.bus_events.frame(verdict.message, verdict.values)
            self._changes(verdict.message, verdict.values, now_ns)
            self.latest[verdict.message] = verdict.values

    def _new_run(self, now_ns: int) -> None:
        if self.last_ns is not None:
            self._event(f"frames again after {(now_ns - self.last_ns) / 1e9:.1f} s of silence: "
                        "a new run", now_ns)
        self.judge, self._judged = FrameJudge(self.dbc, now_ns), True
        self.bus_events = BusEvents(self.dbc, self.judge.decoder, self._stream)
        self.timeline.reset()
        self.latest.clear()
        self.counts = dict.fromkeys(self.counts, 0)
        for arrivals in self._arrivals.values():
            arrivals.clear()

    def bus_now(self, now_ns: int) -> int:
        """The bus time read up to: the newest frame's receive time plus how long the reader has
        been idle since. A reader catching up on queued frames (a busy host) is not a silent
        bus, so ages, timeouts and rates are taken at this time, not at the wall clock's."""
        if self.last_ns is None:
            return now_ns
        return self.last_ns + max(0, now_ns - self._read_ns)

    def view(self, now_ns: int) -> dict:
        """The page's state now (JSON-friendly), rows excepted (`Timeline.rows_since`)."""
        bus_ns = self.bus_now(now_ns)
        if self._judged:  # timeouts and bursts: not before the first frame
            self._event_ns = bus_ns
            self.bus_events.poll(bus_ns)
        messages = [self._message(name, bus_ns) for name in self.judge.messages]
        silent_ns = now_ns - (self.last_ns if self.last_ns is not None else self.start_ns)
        silent = silent_ns > SILENCE_NS
        return {"bus": self.bus, "frames": self.frames, "frames_per_s": _count(self._all, bus_ns),
                "reader_lag_ms": max(0, now_ns - bus_ns) / 1e6,
                "newest_frame_s": self.newest_s, "t": self.timeline.t,
                "pace": None if silent else self.timeline.pace(),
                "ignored": dict(self.judge.ignored), "bus_errors": self.bus_errors,
                "silent": silence_reason(self, silent_ns / 1e9) if silent else None,
                "messages": messages, "nodes": self._nodes(), "signals": self.signal_texts(),
                "events": list(self.events)}

    def signal_texts(self) -> dict[str, str]:
        """'MESSAGE.SIGNAL' -> its latest value in DBC resolution (a value-table name as such)."""
        texts = {}
        for message, signals in self._signals.items():
            values = self.latest.get(message, {})
            for name, signal in signals.items():
                texts[f"{message}.{name}"] = signal_text(signal, values.get(name))
        return texts

    def value(self, message: str, signal: str) -> float | None:
        return self.latest.get(message, {}).get(signal)

    def _message(self, name: str, now_ns: int) -> dict:
        state = self.judge.state(name)
        # declares a timeout once the silence is long enough (not before the first frame)
        valid = state.valid(now_ns) if self._judged else False
        age = state.age_ns(now_ns)
        c = state.counts
        status = ("none" if age is None else "stale" if age > state.timeout_ns else
                  "ok" if valid else "recovering")
        return {"name": name, "id": f"0x{self.dbc.message(name).frame_id:03X}",
                "frames": self.counts[name],
                "rate_hz": _rate(self._arrivals[name], now_ns, self._windows[name]),
                "dbc_hz": 1e9 / state.cycle_ns, "age_ms": None if age is None else age / 1e6,
                "status": status,
                "errors": {"counter": c["lost"] + c["repeated"] + c["wrong_sequence"],
                           "crc": c["crc"], "timeout": c["timeout"], "dlc": c["dlc"],
                           "range": c["range"] + c["value_table"]}}

    def _nodes(self) -> dict:
        v = self.value
        mode = v("ECU_Command", "DriveMode")
        plant_hash, ecu_hash = v("PLANT_Heartbeat", "DbcHash"), v("ECU_Heartbeat", "DbcHash")
        return {
            "plant": {"lateness_max_ms": v("PLANT_Status", "LatenessMax"),
                      "overruns": v("PLANT_Status", "Overruns"),
                      "flags": self._raised("PLANT_Status"),
                      "engine_on": v("PLANT_Status", "EngineOn"),
                      "dbc_same": None if plant_hash is None else plant_hash == self.dbc.hash32},
            "ecu": {"lateness_max_ms": None,  # ECU_Status carries no lateness today
                    "overruns": v("ECU_Status", "Overruns"), "flags": self._raised("ECU_Status"),
                    "drive_mode": self.signal_texts_of("ECU_Command", "DriveMode"),
                    "safe": None if mode is None else int(mode) == self._safe_mode,
                    "case": self.signal_texts_of("ECU_Status", "Case"),
                    "dbc_same": None if ecu_hash is None else ecu_hash == self.dbc.hash32}}

    def signal_texts_of(self, message: str, signal: str) -> str:
        return signal_text(self._signals[message][signal], self.value(message, signal))

    def _raised(self, message: str) -> list[str]:
        return [signal for (m, signal) in FLAGS if m == message and self.value(m, signal)]

    def _changes(self, message: str, values: dict[str, float], now_ns: int) -> None:
        """Beside the events: the clutch or drive mode changed, new overruns."""
        before = self.latest.get(message)
        for (m, signal), text in STATES.items():
            if m != message or before is None or before[signal] == values[signal]:
                continue
            shown = signal_text(self._signals[m][signal], values[signal])
            self._event(f"{text} {shown}", now_ns)

    def _feed(self, event: Event) -> None:
        """A bus event into the feed: its words, and whether something failed."""
        text = f"{event.subject} {event.cause}" + (f": {event.action}" if event.action else "")
        self.events.append({"wall_s": event.wall_s, "t": event.t_s, "text": text,
                            "kind": event.kind.value, "failed": bool(event.failed)})

    def _event(self, text: str, now_ns: int) -> None:
        self.events.append({"wall_s": now_ns / 1e9, "t": self.timeline.t, "text": text,
                            "kind": "state", "failed": False})


def signal_text(signal: Signal, value: float | None) -> str:
    """The page's text of one signal value: '-' before the first frame."""
    if value is None:
        return "-"
    if signal.choices and int(value) in signal.choices:
        return str(signal.choices[int(value)])
    return str(to_resolution(value, float(signal.scale)))


def silence_reason(state: LiveState, silent_s: float) -> str:
    """Why nothing shows: what the dashboard listens on and what to try."""
    heard = (f"{plural(state.frames, 'frame')} so far, none for {silent_s:.1f} s" if state.frames
             else f"no frame in {silent_s:.1f} s")
    foreign = sum(state.judge.ignored.values())
    if foreign and foreign == state.frames:
        return (f"{heard} of this DBC's messages on {state.bus} ({foreign} other frames): "
                "another DBC (--dbc)?")
    other = state.elsewhere() if not state.frames else None
    if other:
        return f"{heard} on {state.bus}; {other}"
    return (f"{heard} on {state.bus}. No run? Start one on this bus: {state.run_hint} "
            "(`hevhil run` without bus flags takes a port of its own)")


def _book(arrivals: deque[int], now_ns: int, window_ns: int) -> None:
    arrivals.append(now_ns)
    _trim(arrivals, now_ns, window_ns)


def _trim(arrivals: deque[int], now_ns: int, window_ns: int) -> None:
    while arrivals and arrivals[0] < now_ns - window_ns:
        arrivals.popleft()


def _count(arrivals: deque[int], now_ns: int) -> float:
    """Frames in the last second before `now_ns`."""
    _trim(arrivals, now_ns, WINDOW_NS)
    return float(len(arrivals))


def _rate(arrivals: deque[int], now_ns: int, window_ns: int) -> float | None:
    """Mean frames per second between the frames of the window (None below two frames)."""
    _trim(arrivals, now_ns, window_ns)
    if len(arrivals) < 2 or arrivals[-1] == arrivals[0]:
        return None
    return (len(arrivals) - 1) / ((arrivals[-1] - arrivals[0]) / 1e9)
