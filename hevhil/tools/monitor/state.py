"""What `hevhil monitor` knows about the bus: per-message statistics, fed frame by frame.

`MonitorState.ingest(msg)` books each frame's arrival (the measured period and the bus load
of the last second) and judges it through the nodes' own frame pipeline (`codec.Decoder`
without a node: DLC, the E2E profile-2 CRC, range and value table, the alive counter and the
receiver state the nodes gate on). `refresh(now_ns)` takes the time the render shows and
declares timeouts; the signals shown are each message's last good values.

Times are the frames' own timestamps (`msg.timestamp`, the kernel's receive time on socketcan
and udp_multicast, wall clock), not the moment Python got round to them: a monitor busy
redrawing must not see the bus as bursty. `refresh(now)` takes a wall-clock time too. Tests
feed frames with made-up timestamps and get exact periods and staleness.

The nodes' events as the bus shows them (`hevhil.analysis.bus_events`: safe-state flags, a
message or a node gone and back, bursts of rejected frames) are kept in `events`, the newest
last, stamped with the frames' time.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field

import can
from cantools.database.can import Message

from hevhil.analysis.bus_events import BusEvents
from hevhil.protocol.codec import Decoder
from hevhil.protocol.dbc import Dbc
from hevhil.protocol.layout import SignalLayout
from hevhil.protocol.receiver import MessageState
from hevhil.runtime.events import Event, Events
from hevhil.tools.busload import dbc_bitrate, frame_bits_worst_case

WINDOW_NS = 1_000_000_000  # measured period and bus load over the last second
EVENTS_KEPT = 200


def nominal_bits(dlc: int, extended: bool = False) -> int:
    """Bits of a classical data frame without stuffing, interframe space included.

    SOF, ID, RTR/SRR+IDE(+RTR), reserved, DLC, data, CRC 15 + delimiter, ACK 2, EOF 7, IFS 3:
    47 + 8*DLC for an 11-bit ID, 67 + 8*DLC for a 29-bit one. Stuff bits depend on the data;
    the worst case (busload.frame_bits_worst_case) bounds them from above.
    """
    return (67 if extended else 47) + 8 * dlc


@dataclass
class MessageStats:
    """One DBC message as seen on the bus."""

    message: Message
    cycle_ms: int
    receiver: MessageState
    frames: int = 0
    arrivals: deque[int] = field(default_factory=deque)
    last_ns: int | None = None

    @property
    def name(self) -> str:
        return self.message.name

    def period_ms(self) -> float | None:
        """Mean interval between the frames of the last second."""
        if len(self.arrivals) < 2:
            return None
        return (self.arrivals[-1] - self.arrivals[0]) / (len(self.arrivals) - 1) / 1e6

    def errors(self) -> dict[str, int]:
        counts = self.receiver.counts
        return {"counter": counts["lost"] + counts["repeated"] + counts["wrong_sequence"],
                "crc": counts["crc"], "range": counts["range"] + counts["value_table"],
                "timeout": counts["timeout"], "dlc": counts["dlc"]}


class MonitorState:
    """Everything the console shows; `ingest` per frame, `refresh` per redraw."""

    def __init__(self, dbc: Dbc, start_ns: int, bitrate: int | None = None,
                 bus_description: str = "") -> None:
        self.dbc = dbc
        self.bitrate = bitrate or dbc_bitrate(dbc.db) or 500_000
        self.bus_description = bus_description
        self.start_ns = start_ns
        self.now_ns = start_ns
        self.frames = 0
        self.bus_errors = 0
        self.logged_to = ""
        self.receiver = Decoder(dbc, start_ns=start_ns)
        self._load: deque[tuple[int, int, int]] = deque()  # (arrival ns, nominal, worst bits)
        self._bits = [0, 0]
        self.messages: dict[int, MessageStats] = {
            m.frame_id: MessageStats(m, dbc.cycle_ms[m.name], self.receiver.states[m.name])
            for m in dbc.db.messages}
        self.events: deque[Event] = deque(maxlen=EVENTS_KEPT)
        self._event_ns = start_ns
        stream = Events("bus", wall=lambda: self._event_ns / 1e9)
        stream.subscribe(self.events.append)
        self.bus_events = BusEvents(dbc, self.receiver, stream)
        self._names = {m.frame_id: m.name for m in dbc.db.messages}

    @property
    def ignored(self) -> Counter[str]:
        """Frames that are no DBC message (error, remote, extended, unknown ID), by kind."""
        return self.receiver.ignored

    def ingest(self, msg: can.Message, fallback_ns: int = 0) -> None:
        """Book and judge one received frame; `fallback_ns` if it has no timestamp."""
        arrival_ns = int(msg.timestamp * 1e9) if msg.timestamp else fallback_ns
        self.frames += 1
        self._book_load(arrival_ns, msg)
        stats = None if msg.is_extended_id else self.messages.get(msg.arbitration_id)
        if stats is not None and not (msg.is_error_frame or msg.is_remote_frame):
            stats.frames += 1
            stats.last_ns = arrival_ns
            stats.arrivals.append(arrival_ns)
            while stats.arrivals[0] < arrival_ns - WINDOW_NS:
                stats.arrivals.popleft()
        values = self.receiver.decode(msg, arrival_ns)
        if values is not None:
            self._event_ns = arrival_ns
            self.bus_events.frame(self._names[msg.arbitration_id], values)

    def refresh(self, now_ns: int) -> None:
        """Take the time to show; declare the timeouts of messages that went silent."""
        self.now_ns = now_ns
        while self._load and self._load[0][0] < now_ns - WINDOW_NS:
            _, nominal, worst = self._load.popleft()
            self._bits[0] -= nominal
            self._bits[1] -= worst
        for stats in self.messages.values():
            stats.receiver.valid(now_ns)  # declares a timeout once the silence is long enough
        self._event_ns = now_ns
        self.bus_events.poll(now_ns)

    def bus_load(self) -> tuple[float, float]:
        """(measured, worst-case-stuffed) fraction of the bitrate over the last second."""
        window_s = min(WINDOW_NS, max(self.now_ns - self.start_ns, 1)) / 1e9
        return (self._bits[0] / window_s / self.bitrate, self._bits[1] / window_s / self.bitrate)

    def frame_rate(self) -> float:
        window_s = min(WINDOW_NS, max(self.now_ns - self.start_ns, 1)) / 1e9
        return len(self._load) / window_s

    def signals(self, message: str) -> dict[str, object]:
        """The last good values of `message` as shown: value-table labels, DBC resolution."""
        values = self.receiver.last.get(message, {})
        layout = self.dbc.layout(message)
        return {name: shown(value, layout.signal(name), self.dbc)
                for name, value in values.items()}

    def latest(self, message: str, signal: str) -> object | None:
        """The shown value of `signal` in the last good `message` frame, or None."""
        return self.signals(message).get(signal)

    def _book_load(self, arrival_ns: int, msg: can.Message) -> None:
        nominal = nominal_bits(msg.dlc, msg.is_extended_id)
        worst = frame_bits_worst_case(min(msg.dlc, 8), msg.is_extended_id)
        self._load.append((arrival_ns, nominal, worst))
        self._bits[0] += nominal
        self._bits[1] += worst


def shown(value: float, signal: SignalLayout, dbc: Dbc) -> object:
    """A value as the console shows it: its value-table label, or rounded to the digits its
    DBC scale has (9.200000000000001 -> 9.2)."""
    if signal.choices is not None and signal.name in dbc.enums:
        return dbc.enum(signal.name)(int(value)).name
    return to_resolution(value, signal.scale)


def to_resolution(value: object, scale: float, offset: float = 0.0) -> object:
    """A scaled float rounded to the digits its DBC scale and offset have
    (9.200000000000001 -> 9.2)."""
    if not isinstance(value, float):
        return value
    return round(value, min(max(_places(scale), _places(offset)), 9))


def _places(number: float) -> int:
    digits = repr(float(number)).rstrip("0")
    return len(digits.split(".")[1]) if "." in digits and "e" not in digits else \
        (int(digits.split("e-")[1]) + 1 if "e-" in digits else 0)
