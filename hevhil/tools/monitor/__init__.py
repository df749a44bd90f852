"""`hevhil monitor`: a live console of the bus, in the manner of ControlDesk and `cantools monitor`.

The Notifier's listener (`hevhil.canio.inbox.Inbox`) only queues frames with their arrival time; the
main loop drains the queue into a `MonitorState` (each frame judged by the nodes' own frame
pipeline) and, at REDRAW_HZ, redraws `render(state)`, a pure function of the state, so the
tests render a fed state without a terminal.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Callable, Iterable

import can
from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from hevhil.canio import live_runs
from hevhil.canio.bus import add_bus_arguments, open_bus
from hevhil.canio.inbox import Inbox
from hevhil.canio.recording import add_log_argument, check_log_path, open_log
from hevhil.console import plural
from hevhil.protocol.dbc import E2E_SIGNALS, load_dbc
from hevhil.tools.monitor.state import MessageStats, MonitorState

REDRAW_HZ = 15
log = logging.getLogger(__name__)
ERROR_COLUMNS = (("counter", "counter"), ("CRC", "crc"), ("range", "range"),
                 ("timeout", "timeout"), ("DLC", "dlc"))


EVENTS_SHOWN = 8
# The layout by terminal width: compact below MEDIUM_WIDTH columns (an 80x24 terminal: the
# message, its state, period and age, its rejected frames in one column), the error counts
# in columns of their own from MEDIUM_WIDTH, every column and the signals from FULL_WIDTH.
MEDIUM_WIDTH, FULL_WIDTH = 120, 180
TALL = 40  # rows: below this, tables without borders and as many events as still fit
ERROR_SHORT = {"counter": "ctr", "crc": "crc", "range": "rng", "timeout": "tmo", "dlc": "dlc"}


def render(state: MonitorState, width: int | None = None, height: int | None = None) -> Group:
    """The whole console for a terminal of `width` x `height` (None: as wide and tall as it
    takes): a header, the messages table, the nodes table, the newest events."""
    wide = width is None or width >= FULL_WIDTH
    tall = height is None or height >= TALL
    if wide and tall:
        return Group(_header(state), messages_table(state), nodes_table(state),
                     events_table(state))
    medium = width is None or width >= MEDIUM_WIDTH
    header = _header_lines(state)
    messages = messages_table(state, columns="full" if wide else "medium" if medium
                              else "compact", boxed=tall)
    nodes = nodes_table(state, boxed=tall, compact=not medium)
    used = len(header) + _lines(messages, tall) + _lines(nodes, tall)
    room = EVENTS_SHOWN if height is None else max(1, height - used - (5 if tall else 2))
    return Group(*header, messages, nodes,
                 events_table(state, min(room, EVENTS_SHOWN), tall, expand=True))


def _table(title: str, boxed: bool, expand: bool = False, header: bool = True) -> Table:
    """A table titled on its left; without borders (and with narrower padding) unless boxed."""
    if boxed:
        return Table(title=title, title_justify="left", expand=expand, show_header=header)
    return Table(title=title, title_justify="left", expand=expand, show_header=header,
                 box=None, padding=(0, 1))


def _lines(table: Table, boxed: bool) -> int:
    """Lines a table of one-line rows takes: title, header, rows, and borders if boxed."""
    return 2 + table.row_count + (3 if boxed else 0)


def events_table(state: MonitorState, shown_n: int = EVENTS_SHOWN, boxed: bool = True,
                 expand: bool = False) -> Table:
    """The newest events the bus showed (safe states, messages and nodes gone and back,
    rejected frames), newest first; a fault in red."""
    table = _table("events (as the bus shows them; the nodes' own console says why)"
                   if boxed else "events, newest first", boxed, expand=expand, header=boxed)
    table.add_column("event", overflow="fold" if boxed else "ellipsis", no_wrap=not boxed)
    shown = list(state.events)[-shown_n:][::-1]
    for event in shown:
        table.add_row(Text(event.line(), style="red" if event.failed else "green"))
    if not shown:
        table.add_row(Text("none", style="dim"))
    return table


def _header(state: MonitorState) -> Text:
    return Text(" | ".join([_bus(state), *_traffic(state, compact=False)]), style="bold")


def _bus(state: MonitorState) -> str:
    return f"bus {state.bus_description}" if state.bus_description else "bus"


def _traffic(state: MonitorState, compact: bool) -> list[str]:
    """The header's traffic parts: frames, rate, load, and what was ignored or failed."""
    measured, worst = state.bus_load()
    load = f"load {measured:.1%} of {state.bitrate / 1000:g} kbit/s"
    parts = [f"{plural(state.frames, 'frame')}, {state.frame_rate():.0f}"
             + ("/s" if compact else " frames/s"),
             load + (f" (<= {worst:.1%})" if compact
                     else f" (<= {worst:.1%} with worst-case stuffing)")]
    if state.ignored:
        parts.append("ignored " + ", ".join(f"{k} {v}" for k, v in sorted(state.ignored.items())))
    if state.bus_errors:
        parts.append(f"bus errors {state.bus_errors}")
    if state.logged_to:
        parts.append(("log " if compact else "logging to ") + str(state.logged_to))
    return parts


def _header_lines(state: MonitorState) -> list[Text]:
    """The header as two lines cut to the terminal: the traffic, then the bus."""
    parts = _traffic(state, compact=True)
    return [Text(" | ".join(parts), style="bold", no_wrap=True, overflow="ellipsis"),
            Text(_bus(state), no_wrap=True, overflow="ellipsis")]


def messages_table(state: MonitorState, columns: str = "full", boxed: bool = True) -> Table:
    """One row per DBC message: rate vs the DBC cycle time, staleness, rejected frames.
    `columns`: "full" (every column and the signals), "medium" (no signals), "compact"."""
    # judged on this process's own arrival times: a stall of the monitor's own reads a
    # timeout here that the nodes may not have had
    table = _table("messages (as this monitor receives them)" if boxed else "messages", boxed)
    compact = columns == "compact"
    if compact:
        titles: tuple[str, ...] = ("message", "state", "period/DBC ms", "age ms")
    else:
        titles = ("ID", "message", "frames", "period ms", "DBC ms", "age ms", "state",
                  *(title for title, _ in ERROR_COLUMNS))
    for title in titles:
        table.add_column(title, justify="left" if title in ("message", "state") else "right",
                         no_wrap=True)
    if compact:
        table.add_column("rejected", ratio=1, no_wrap=True, overflow="ellipsis")
    elif columns == "full":
        table.add_column("signals", ratio=1, overflow="fold")
    for frame_id in sorted(state.messages):
        stats = state.messages[frame_id]
        errors = stats.errors()
        period = stats.period_ms()
        age_ns = None if stats.last_ns is None else state.now_ns - stats.last_ns
        shown_period = "-" if period is None else f"{period:.2f}"
        age = "-" if age_ns is None else f"{age_ns / 1e6:.0f}"
        if compact:
            table.add_row(stats.name, _state(stats, state.now_ns),
                          f"{shown_period}/{stats.cycle_ms}", age, _rejected(errors))
            continue
        table.add_row(
            f"0x{frame_id:03X}", stats.name, str(stats.frames), shown_period,
            str(stats.cycle_ms), age, _state(stats, state.now_ns),
            *(_count(errors[key]) for _, key in ERROR_COLUMNS),
            *([_signals(state, stats)] if columns == "full" else []))
    return table


def _rejected(errors: dict[str, int]) -> Text:
    told = [f"{ERROR_SHORT[key]} {errors[key]}" for _, key in ERROR_COLUMNS if errors[key]]
    return Text(" ".join(told), style="bold red") if told else Text("0", style="dim")


def nodes_table(state: MonitorState, boxed: bool = True, compact: bool = False) -> Table:
    """The two nodes' status from PLANT_Status / ECU_Status / the command and heartbeats;
    `compact`: the DBC check in a word."""
    latest = state.latest
    table = _table("nodes", boxed)
    for title in ("node", "mode", "overruns" if compact else "loop overruns",
                  "lateness" if compact else "lateness max", "flags", "DBC"):
        table.add_column(title, no_wrap=compact, overflow="ellipsis")
    table.add_row("PLANT", f"clutch {_v(latest('PLANT_Speeds', 'ClutchState'))}",
                  _v(latest("PLANT_Status", "Overruns")),
                  _v(latest("PLANT_Status", "LatenessMax"), " ms"),
                  _flags(state, "PLANT_Status", ("CommandTimeout", "DbcMismatch"),
                         f"engine {'on' if latest('PLANT_Status', 'EngineOn') else 'off'}"),
                  _hash(state, "PLANT_Heartbeat", compact))
    table.add_row("ECU", f"drive {_v(latest('ECU_Command', 'DriveMode'))}, "
                         f"case {_v(latest('ECU_Status', 'Case'))}",
                  _v(latest("ECU_Status", "Overruns")), "-",
                  _flags(state, "ECU_Status", ("PlantDataInvalid", "DbcMismatch")),
                  _hash(state, "ECU_Heartbeat", compact))
    return table


def _state(stats: MessageStats, now_ns: int) -> Text:
    if stats.last_ns is None:
        return Text("none", style="red" if stats.receiver.counts["timeout"] else "dim")
    if now_ns - stats.last_ns > stats.receiver.timeout_ns:
        return Text("STALE", style="bold red")
    if not stats.receiver.valid(now_ns):
        return Text("recovering", style="yellow")
    return Text("ok", style="green")


def _count(value: int) -> Text:
    return Text(str(value), style="bold red" if value else "dim")


def _signals(state: MonitorState, stats: MessageStats) -> str:
    units = {s.name: s.unit for s in stats.message.signals}
    return ", ".join(f"{name} {_with_unit(value, units[name])}"
                     for name, value in state.signals(stats.name).items()
                     if name not in E2E_SIGNALS)


def _with_unit(value: object, unit: str | None) -> str:
    """`800.0 rpm`; a value-table name (SLIPPING) stands alone."""
    if isinstance(value, str) or not unit:
        return str(value)
    return f"{value} {unit}"


def _v(value: object, unit: str = "") -> str:
    return "-" if value is None else f"{value}{unit}"


def _flags(state: MonitorState, message: str, names: Iterable[str], *extra: str) -> str:
    raised = [name for name in names if state.latest(message, name)]
    return ", ".join([*extra, *raised]) if raised or extra else "-"


def _hash(state: MonitorState, heartbeat: str, compact: bool = False) -> Text:
    value = state.latest(heartbeat, "DbcHash")
    if not isinstance(value, int):
        return Text("-", style="dim")
    if compact:
        same = value == state.dbc.hash32
        return Text("same" if same else f"DIFFERS 0x{value:08X}",
                    style="green" if same else "bold red")
    if value == state.dbc.hash32:
        return Text(f"0x{value:08X} same as ours", style="green")
    return Text(f"0x{value:08X} differs from ours 0x{state.dbc.hash32:08X}", style="bold red")


def add_monitor_arguments(parser: argparse.ArgumentParser) -> None:
    add_bus_arguments(parser)
    add_log_argument(parser)
    parser.add_argument("--dbc", metavar="FILE", help="DBC (default: the shipped one)")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    parser.add_argument("--once", action="store_true",
                        help="listen for --duration S (default 1 s), print the console once, exit")


def run_monitor(args: argparse.Namespace) -> int:
    dbc = load_dbc(args.dbc)
    if args.log is not None:
        check_log_path(args.log)  # before the bus opens: a bad name is a usage error
    live_runs.follow_announced(args, "monitor")
    bus, description = open_bus(args)
    state = MonitorState(dbc, time.time_ns(), getattr(args, "bitrate", None), description)
    inbox = Inbox()
    silence = live_runs.Silence("monitor", args, description)
    listeners: list = [inbox, silence]
    recorder = None
    if args.log is not None:
        recorder = open_log(args.log, dbc=dbc, bus=description, role="monitor")
        listeners.append(recorder)
        state.logged_to = str(args.log)
    notifier = None
    try:
        notifier = can.Notifier(bus, listeners, timeout=0.1)
        log_note = f"; logging to {args.log}" if recorder is not None else ""
        log.info("listening on %s%s", description, log_note)
        silence.start()
        duration = args.duration if args.duration is not None else (1.0 if args.once else None)
        if args.once:
            follow(state, inbox, duration)
            console = Console()
            if console.is_terminal:
                console.print(render(state, console.width, console.height))
            else:  # a log or a pipe: don't squeeze it to 80 columns
                Console(width=200).print(render(state))
        else:
            with Live(render(state), auto_refresh=False, screen=False) as live:
                def redraw() -> None:  # the terminal's size now: it may have been resized
                    width, height = live.console.size
                    live.update(render(state, width, height), refresh=True)

                follow(state, inbox, duration, redraw)
    finally:
        silence.stop()
        if notifier is not None:
            notifier.stop()
        bus.shutdown()
        if recorder is not None:
            recorder.stop()
    return 0


def follow(state: MonitorState, inbox: Inbox, duration_s: float | None,
           redraw: Callable[[], None] | None = None) -> None:
    """Drain the inbox into `state`, refreshing at REDRAW_HZ, for `duration_s` (None: forever)."""
    end = None if duration_s is None else time.time_ns() + int(duration_s * 1e9)
    period_ns = int(1e9 / REDRAW_HZ)
    next_draw = time.time_ns()
    try:
        while end is None or time.time_ns() < end:
            first = inbox.get(timeout_s=max(0.0, (next_draw - time.time_ns()) / 1e9))
            if first is not None:
                fallback = time.time_ns()  # only for a bus that gives frames no timestamp
                state.ingest(first[1], fallback)
                for _, msg in inbox.drain():
                    state.ingest(msg, fallback)
            now = time.time_ns()
            if now >= next_draw:
                state.bus_errors = sum(inbox.errors.values())
                state.refresh(now)
                if redraw is not None:
                    redraw()
                next_draw = now + period_ns
    except KeyboardInterrupt:
        pass
    state.bus_errors = sum(inbox.errors.values())
    state.refresh(time.time_ns())
