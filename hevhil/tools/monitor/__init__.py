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


def render(state: MonitorState) -> Group:
    """The whole console: a header line, the messages table, the nodes table, the events."""
    return Group(_header(state), messages_table(state), nodes_table(state),
                 events_table(state))


def events_table(state: MonitorState) -> Table:
    """The newest events the bus showed (safe states, messages and nodes gone and back,
    rejected frames), newest first; a fault in red."""
    table = Table(title="events (as the bus shows them; the nodes' own console says why)",
                  title_justify="left")
    table.add_column("event", overflow="fold")
    shown = list(state.events)[-EVENTS_SHOWN:][::-1]
    for event in shown:
        table.add_row(Text(event.line(), style="red" if event.failed else "green"))
    if not shown:
        table.add_row(Text("none", style="dim"))
    return table


def _header(state: MonitorState) -> Text:
    measured, worst = state.bus_load()
    parts = [f"bus {state.bus_description}" if state.bus_description else "bus",
             f"{plural(state.frames, 'frame')}, {state.frame_rate():.0f} frames/s",
             f"load {measured:.1%} of {state.bitrate / 1000:g} kbit/s "
             f"(<= {worst:.1%} with worst-case stuffing)"]
    if state.ignored:
        parts.append("ignored " + ", ".join(f"{k} {v}" for k, v in sorted(state.ignored.items())))
    if state.bus_errors:
        parts.append(f"bus errors {state.bus_errors}")
    if state.logged_to:
        parts.append(f"logging to {state.logged_to}")
    return Text(" | ".join(parts), style="bold")


def messages_table(state: MonitorState) -> Table:
    """One row per DBC message: rate vs the DBC cycle time, staleness, rejected frames."""
    table = Table(title="messages", title_justify="left")
    for title in ("ID", "message", "frames", "period ms", "DBC ms", "age ms", "state",
                  *(title for title, _ in ERROR_COLUMNS)):
        table.add_column(title, justify="left" if title in ("message", "state") else "right",
                         no_wrap=True)
    table.add_column("signals", ratio=1, overflow="fold")
    for frame_id in sorted(state.messages):
        stats = state.messages[frame_id]
        errors = stats.errors()
        period = stats.period_ms()
        age_ns = None if stats.last_ns is None else state.now_ns - stats.last_ns
        table.add_row(
            f"0x{frame_id:03X}", stats.name, str(stats.frames),
            "-" if period is None else f"{period:.2f}", str(stats.cycle_ms),
            "-" if age_ns is None else f"{age_ns / 1e6:.0f}",
            _state(stats, state.now_ns),
            *(_count(errors[key]) for _, key in ERROR_COLUMNS),
            _signals(state, stats))
    return table


def nodes_table(state: MonitorState) -> Table:
    """The two nodes' status from PLANT_Status / ECU_Status / the command and heartbeats."""
    latest = state.latest
    table = Table(title="nodes", title_justify="left")
    for title in ("node", "mode", "loop overruns", "lateness max", "flags", "DBC"):
        table.add_column(title)
    table.add_row("PLANT", f"clutch {_v(latest('PLANT_Speeds', 'ClutchState'))}",
                  _v(latest("PLANT_Status", "Overruns")),
                  _v(latest("PLANT_Status", "LatenessMax"), " ms"),
                  _flags(state, "PLANT_Status", ("CommandTimeout", "DbcMismatch"),
                         f"engine {'on' if latest('PLANT_Status', 'EngineOn') else 'off'}"),
                  _hash(state, "PLANT_Heartbeat"))
    table.add_row("ECU", f"drive {_v(latest('ECU_Command', 'DriveMode'))}, "
                         f"case {_v(latest('ECU_Status', 'Case'))}",
                  _v(latest("ECU_Status", "Overruns")), "-",
                  _flags(state, "ECU_Status", ("PlantDataInvalid", "DbcMismatch")),
                  _hash(state, "ECU_Heartbeat"))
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


def _hash(state: MonitorState, heartbeat: str) -> Text:
    value = state.latest(heartbeat, "DbcHash")
    if not isinstance(value, int):
        return Text("-", style="dim")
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
            if not console.is_terminal:
                console = Console(width=200)  # a log or a pipe: don't squeeze it to 80 columns
            console.print(render(state))
        else:
            with Live(render(state), auto_refresh=False, screen=False) as live:
                follow(state, inbox, duration, lambda: live.update(render(state), refresh=True))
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
