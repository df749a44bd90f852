"""`hevhil dump`: one line per frame in candump's default format, on any python-can bus.

candump cannot attach to udp_multicast; this prints the same text so that `grep`, `awk` and
`python -m cantools decode` work there as they do on vcan0. The layout is can-utils' own
(candump.c + lib.c `sprint_long_canframe`, no timestamp, no colour):

    "  vcan0  0B1   [8]  12 34 56 78 9A BC DE F0"
    "  vcan0  12345678   [2]  01 02"          extended ID
    "  vcan0  123   [0]  remote request"

two spaces, the interface name right-aligned to the longest one, two spaces, the ID (3 hex
digits, 8 for extended; standard IDs indented by 5 once an extended frame has been seen),
three spaces, [DLC], then " XX" per byte after one more space. `--decode` appends what
`cantools decode --single-line` would: ` :: NAME(Signal: value unit, ...)`.

Beside the frames, the nodes' events as the bus shows them (`hevhil.analysis.bus_events`: a
node's safe state set and cleared, a message or a node gone and back, bursts of rejected
frames) are one line each on stderr, as they happen, so stdout stays candump's
(`--no-events`: frames only).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from typing import TextIO

import can
import cantools
from cantools.database.can import Message

from hevhil.analysis.bus_events import BusEvents
from hevhil.canio import live_runs
from hevhil.canio.bus import add_bus_arguments, open_bus, resolve
from hevhil.protocol.codec import Decoder
from hevhil.protocol.dbc import Dbc, load_dbc
from hevhil.runtime.events import ConsoleSink, Events
from hevhil.tools.monitor.state import to_resolution

log = logging.getLogger(__name__)
POLL_NS = 100_000_000  # timeouts and bursts are looked at this often


class BusWatch:
    """The events of the frames dump sees (`BusEvents`), one console line each on stderr."""

    def __init__(self, dbc: Dbc) -> None:
        self.decoder = Decoder(dbc, start_ns=time.time_ns())
        events = Events("bus")
        events.subscribe(ConsoleSink(logging.getLogger(f"{__name__}.events")))
        self.events = BusEvents(dbc, self.decoder, events)
        self._names = {m.frame_id: m.name for m in dbc.db.messages}
        self._polled = 0

    def see(self, msg: can.Message | None) -> None:
        """A frame received (None: none came for a while)."""
        now = time.time_ns()
        if msg is not None:
            values = self.decoder.decode(msg, int(msg.timestamp * 1e9) if msg.timestamp else now)
            if values is not None:
                self.events.frame(self._names[msg.arbitration_id], values)
        if now - self._polled >= POLL_NS:
            self.events.poll(now)
            self._polled = now


class CandumpFormatter:
    """candump's line layout; remembers whether an extended frame was seen (as candump does)."""

    def __init__(self, ifname: str, width: int | None = None) -> None:
        self.ifname = ifname
        self.width = len(ifname) if width is None else width
        self.indent_sff = False

    def line(self, msg: can.Message) -> str:
        if msg.is_extended_id or msg.is_error_frame:
            self.indent_sff = True
        return f"  {self.ifname:>{self.width}}  {self.frame(msg)}"

    def frame(self, msg: can.Message) -> str:
        """The part lib.c's sprint_long_canframe writes (classical CAN)."""
        if msg.is_error_frame:
            can_id = f"{0x20000000 | msg.arbitration_id:08X}  "
        elif msg.is_extended_id:
            can_id = f"{msg.arbitration_id:08X}  "
        elif self.indent_sff:
            can_id = f"     {msg.arbitration_id:03X}  "
        else:
            can_id = f"{msg.arbitration_id:03X}  "
        head = f"{can_id} [{msg.dlc}] "
        if msg.is_remote_frame:
            return f"{head} remote request"
        data = "".join(f" {byte:02X}" for byte in bytes(msg.data)[: msg.dlc])
        if msg.is_error_frame:
            return head + data + f"{'ERRORFRAME':>{3 * (8 - msg.dlc) + 13}}"
        return head + data


def decoded(db: cantools.database.can.Database, msg: can.Message) -> str:
    """` :: NAME(Sig: value unit, ...)` for a DBC frame, else ' :: Unknown frame id ...'."""
    if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
        return ""
    try:
        message: Message = db.get_message_by_frame_id(msg.arbitration_id)
    except KeyError:
        return f" :: Unknown frame id {msg.arbitration_id} (0x{msg.arbitration_id:x})"
    try:
        values = message.decode(bytes(msg.data), decode_choices=True)
    except Exception as exc:  # noqa: BLE001 - bus input: a bad frame is printed, never fatal
        return f" :: {message.name}: cannot decode: {exc}"
    assert isinstance(values, dict)  # no multiplexed messages in a hevhil DBC
    signals = {s.name: s for s in message.signals}
    parts = []
    for name, value in values.items():
        signal = signals[name]
        unit = signal.unit
        # in the DBC's resolution: 0.58, not 0.5800000000000001
        shown = to_resolution(value, float(signal.scale), float(signal.offset))
        parts.append(f"{name}: {shown}{' ' + unit if unit and not isinstance(value, str) else ''}")
    return f" :: {message.name}({', '.join(parts)})"


def dump(bus: can.BusABC, formatter: CandumpFormatter, out: TextIO, *,
         db: cantools.database.can.Database | None = None, duration_s: float | None = None,
         count: int | None = None, watch: BusWatch | None = None,
         silence: live_runs.Silence | None = None) -> int:
    """Print frames until `duration_s` passes or `count` frames were printed; return the count.
    `watch` sees every frame too, and tells the events it finds; `silence` hears of each."""
    deadline = None if duration_s is None else time.monotonic() + duration_s
    printed = 0
    while count is None or printed < count:
        timeout = 0.5 if deadline is None else deadline - time.monotonic()
        if timeout <= 0:
            break
        msg = bus.recv(timeout=min(timeout, 0.1 if watch is not None else 0.5))
        if watch is not None:
            watch.see(msg)
        if msg is None:
            continue
        if silence is not None:
            silence.heard()
        line = formatter.line(msg) + (decoded(db, msg) if db is not None else "")
        out.write(line + "\n")
        out.flush()  # candump flushes every frame, so pipes see frames as they come
        printed += 1
    return printed


def add_dump_arguments(parser: argparse.ArgumentParser) -> None:
    add_bus_arguments(parser)
    parser.add_argument("--decode", action="store_true",
                        help="append the signals decoded with the DBC")
    parser.add_argument("--dbc", metavar="FILE", help="DBC for --decode (default: the shipped one)")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    parser.add_argument("--count", type=int, metavar="N", help="stop after N frames")
    parser.add_argument("--ifname", metavar="NAME",
                        help="interface name printed in each line (default: the bus channel)")
    parser.add_argument("--no-events", action="store_true",
                        help="no event lines on stderr (safe states, timeouts, rejected frames)")


def run_dump(args: argparse.Namespace) -> int:
    dbc = load_dbc(args.dbc) if args.decode or not args.no_events else None
    db = dbc.db if dbc is not None and args.decode else None
    watch = BusWatch(dbc) if dbc is not None and not args.no_events else None
    live_runs.follow_announced(args, "dump")
    ifname = args.ifname or str(resolve(args)["channel"])
    bus, description = open_bus(args)
    log.info("%s", description)
    silence = live_runs.Silence("dump", args, description).start()
    try:
        dump(bus, CandumpFormatter(ifname), sys.stdout, db=db, duration_s=args.duration,
             count=args.count, watch=watch, silence=silence)
    except BrokenPipeError:
        # `hevhil dump | head` closed the pipe: stop quietly, as candump does.
        sys.stdout = None
    finally:
        silence.stop()
        bus.shutdown()
    return 0
