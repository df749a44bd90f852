"""What the two node loops share: start-up, their clocks, cyclic frames, sending and the summary.

- `start(args, node)` loads the DBC and the configuration, checks the case against the DBC,
  opens the bus filtered to what the node receives and says what it resolved, in one line
  each; a node's loop then reads the bus itself (`BusReader`).
- `LoopTiming` is the loop's clock: the control period from the DBC, the plant's 1 ms step,
  how many plant steps one control step holds.
- `Transmitter` encodes and sends one node's messages and counts what it sent or lost;
  `Cyclic` is a cyclic message's schedule; `DbcIdentity` compares the peer's DBC hash.
- `Started.events` is the node's event stream (`hevhil.runtime.events`): each event one
  console line as it happens, and the list in the summary.
- `run_to_summary` runs a loop and, however it ends, closes the bus and the log (its sidecar
  says how the run ended) and writes the summary; it returns the exit status.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from hevhil.canio import bus as hbus
from hevhil.canio.inbox import BusReader
from hevhil.canio.own_frames import OwnFrames
from hevhil.canio.recording import Recorder, check_log_path, finish_sidecar, open_log
from hevhil.config import Config, load_config
from hevhil.config.paths import default_config_dir, shown
from hevhil.console import plural
from hevhil.errors import ConfigError, DbcError
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import Dbc, load_dbc
from hevhil.runtime.clock import realtime_setup
from hevhil.runtime.drive_cycle import DriveCycle, check_laps
from hevhil.runtime.events import ConsoleSink, EventLog, Events, Kind
from hevhil.runtime.fault_plan import Plan, load_plan
from hevhil.runtime.node_cli import EXIT_OK, EXIT_SAFE_STATE
from hevhil.runtime.stop import Stopped

PLANT_PERIOD_NS = 1_000_000  # the plant model's integration step: the model's, not the DBC's
FAULTS_FILE = "faults.yaml"  # optional in-line fault plan in a config folder
SAID_OUTAGES = 5  # send outages a node reports line by line (a flapping link would flood)
COMMAND, MODE = "ECU_Command", "DriveMode"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LoopTiming:
    """The loop's clock: the DBC's control period in whole plant steps."""

    control_ns: int
    plant_ns: int = PLANT_PERIOD_NS

    @classmethod
    def from_dbc(cls, dbc: Dbc) -> LoopTiming:
        timing = cls(dbc.control_period_ns)
        if timing.control_ns % timing.plant_ns:
            raise DbcError(f"{dbc.path}: the control period {timing.control_ns / 1e6:g} ms is "
                           f"not a whole number of {timing.plant_ns / 1e6:g} ms plant steps")
        return timing

    @property
    def steps_per_control(self) -> int:
        return self.control_ns // self.plant_ns

    @property
    def plant_dt(self) -> float:
        """The plant step in seconds."""
        return self.plant_ns / 1e9

    def control_steps(self, duration_s: float) -> int:
        """Control steps in a run of `duration_s` seconds."""
        return round(duration_s / (self.plant_dt * self.steps_per_control))

    def step_time(self, k: int) -> float:
        """Simulated time of control step k, computed as the in-process harness does."""
        return k * self.steps_per_control * self.plant_dt


def bus_where(description: str) -> str:
    """A bus description without its note on filtering: where, for an error line."""
    return description.split(" (")[0]


@dataclass
class Started:
    """A node's resources once start-up succeeded."""

    dbc: Dbc
    config: Config
    bus: can.BusABC
    bus_description: str
    inbox: BusReader
    args: argparse.Namespace | None = None
    faults: Plan | None = None
    recorder: Recorder | None = None
    events: Events = field(default_factory=lambda: Events("node"))
    event_log: EventLog = field(default_factory=EventLog)

    @property
    def timing(self) -> LoopTiming:
        return LoopTiming.from_dbc(self.dbc)

    @property
    def bus_where(self) -> str:
        return bus_where(self.bus_description)


    def close(self, ended: Mapping[str, Any] | None = None) -> None:
        """Close the bus and the log; the log's sidecar gets `ended` (how the run ended)."""
        self.bus.shutdown()
        if self.recorder is not None:
            self.recorder.stop()
            finish_sidecar(self.recorder.path, frames=self.recorder.written, **(ended or {}))

    def record_sent(self, frame: can.Message) -> None:
        """Log a frame this node sent (a socketcan bus does not echo a node's own frames)."""
        if self.recorder is not None:
            self.recorder.log(frame)


def _reason(exc: Exception) -> str:
    """python-can's message, with the OS error under it when there is one (udp_multicast's
    message alone is "failed to send via socket")."""
    cause = exc.__cause__
    if isinstance(cause, OSError) and str(cause) not in str(exc):
        return f"{exc} ({cause})"
    return str(exc)


class Transmitter:
    """The frames one node sends: an Encoder per DBC message, sends and send errors counted."""

    def __init__(self, started: Started, node: str) -> None:
        self.io = started
        self.events = started.events
        self.encoders = {m.name: Encoder(started.dbc, m.name) for m in started.dbc.sent_by(node)}
        self.sent: Counter[str] = Counter()
        self.errors: Counter[str] = Counter()
        self.lost_in_outage = 0  # frames lost since sends last succeeded
        self.outages = 0

    def send(self, name: str, signals: Mapping[str, Any], step: int | None = None) -> None:
        frame = self.encoders[name].encode(signals, step)
        if self.io.inbox.own is not None:
            self.io.inbox.own.sent(frame)  # before it is sent: its copy may come back at once
        try:
            self.io.bus.send(frame)
        except can.CanError as exc:  # a full buffer or a bus gone down loses a frame, not the run
            self.errors[type(exc).__name__] += 1
            if not self.lost_in_outage:
                self.outages += 1
                self._say(Kind.SEND_OUTAGE, name, f"cannot be sent: {_reason(exc)}",
                          "frames counted as lost until sends succeed", failed=True)
            self.lost_in_outage += 1
            return
        self.sent[name] += 1
        self.io.record_sent(frame)
        if self.lost_in_outage:
            later = "; further send outages are only counted" if \
                self.outages == SAID_OUTAGES else ""
            self._say(Kind.SEND_RESUMED, name, f"sent again after "
                      f"{plural(self.lost_in_outage, 'lost frame')}{later}", failed=False)
            self.lost_in_outage = 0

    def _say(self, kind: Kind, name: str, cause: str, action: str = "",
             failed: bool | None = None) -> None:
        """An event for each of the first outages; after that they are only counted (a
        flapping link would flood the console)."""
        if self.outages <= SAID_OUTAGES:
            self.events.emit(kind, name, cause, action, failed=failed)

    def summary(self) -> dict[str, Any]:
        return {"sent": dict(self.sent), "send_errors": dict(self.errors),
                "saturated": {n: dict(e.saturated) for n, e in self.encoders.items()
                              if e.saturated}}


def start(args: argparse.Namespace, node: str) -> Started:
    """Load DBC and config, open the bus filtered to what `node` receives, say it all.

    On the realtime clock the process asks for SCHED_FIFO first, so the log writer thread
    inherits the loop's priority too."""
    dbc = load_dbc(args.dbc)
    LoopTiming.from_dbc(dbc)
    dbc.case_code(args.case)
    config = load_config(args.config or default_config_dir())
    faults = fault_plan(args, config, dbc)
    run_laps(args, config, dbc, faults)
    log_path = check_log_path(args.log) if getattr(args, "log", None) else None
    priority = realtime_setup() if getattr(args, "clock", None) == "realtime" else None
    # its own heartbeat too: one it did not send is another bench on this bus (OwnFrames)
    own_ids = {m.frame_id: m.name for m in dbc.sent_by(node) if m.name.endswith("_Heartbeat")}
    bus, description = hbus.open_bus(args, [*(m.frame_id for m in dbc.received_by(node)),
                                            *own_ids])
    recorder = None if log_path is None else open_log(
        log_path, case=args.case, config=config, dbc=dbc, bus=description, role=node.lower())
    own = OwnFrames(own_ids, hbus.resolve(args)["interface"] == "udp_multicast", node,
                    bus_where(description))
    inbox = BusReader(bus, [] if recorder is None else [recorder], own)
    log.info("bus %s", description)
    if priority is not None:
        log.info("%s", priority)
    log.info("dbc %s hash %08x; config %s; case %s; clock %s", shown(dbc.path), dbc.hash32,
             shown(config.folder), args.case, args.clock)
    if faults is not None:
        log.info("in-line faults from %s: %d steps", faults.path, len(faults.steps))
    return Started(dbc, config, bus, description, inbox, args, faults, recorder,
                   *node_events(node))


def node_events(node: str) -> tuple[Events, EventLog]:
    """A node's event stream with its two sinks: the console (the node's own logger) and
    the summary's log."""
    events, kept = Events(node.lower()), EventLog()
    events.subscribe(ConsoleSink(logging.getLogger(f"{node.lower()}_node.events")))
    events.subscribe(kept)
    return events, kept


def fault_plan(args: argparse.Namespace, config: Config, dbc: Dbc) -> Plan | None:
    """The in-line plan of --faults, else the config folder's faults.yaml, else None."""
    path = getattr(args, "faults", None)
    default = Path(config.folder) / FAULTS_FILE
    if path is None and default.is_file():
        path = default
    if path is None:
        return None
    if getattr(args, "clock", "realtime") != "realtime":
        raise ConfigError(f"{path}: in-line faults are timed on a running bench: use "
                          "--clock realtime (a lockstep plant would wait for what was dropped)")
    return load_plan(path, dbc, "inline")


class DbcIdentity:
    """The DBC identity check: the peer's heartbeat DbcHash against our own.

    `check(heartbeat)` takes the peer's last decoded heartbeat (or None) and tells an event
    when the verdict changes; `mismatch` gates actuation until a matching hash is seen.
    """

    def __init__(self, dbc: Dbc, peer_heartbeat: str, events: Events) -> None:
        self.own, self.peer_heartbeat = dbc.hash32, peer_heartbeat
        self.path = dbc.path
        self.events = events
        self.mismatch = False
        self.peer_hash: int | None = None

    def check(self, heartbeat: Mapping[str, float] | None) -> None:
        if heartbeat is None or int(heartbeat["DbcHash"]) == self.peer_hash:
            return
        self.peer_hash = int(heartbeat["DbcHash"])
        self.mismatch = self.peer_hash != self.own
        if self.mismatch:
            self.events.emit(Kind.DBC_MISMATCH, self.peer_heartbeat,
                             f"DbcHash {self.peer_hash:08x} is not ours ({self.own:08x}, "
                             f"{self.path}): another DBC", "refusing to actuate",
                             conditions=("dbc_mismatch",), failed=True)
        else:
            self.events.emit(Kind.DBC_CONFIRMED, self.peer_heartbeat,
                             f"DbcHash {self.own:08x} is ours: the same DBC",
                             conditions=("dbc_mismatch",), failed=False)

    def summary(self) -> dict[str, object]:
        return {"own": f"{self.own:08x}", "mismatch": self.mismatch,
                "peer": None if self.peer_hash is None else f"{self.peer_hash:08x}"}


def heartbeat(dbc: Dbc) -> dict[str, float]:
    """A node's heartbeat signals: the DBC's identity hash and its protocol version."""
    return {"DbcHash": dbc.hash32, "ProtocolVersion": dbc.protocol_version}


def safe_command(dbc: Dbc) -> dict[str, float]:
    """ECU_Command's safe values, what either node falls back to: every signal at zero (no
    torque, clutch open, no starter, no ignition) and DriveMode SAFE."""
    safe = dbc.code(MODE, "SAFE")
    return {name: float(safe) if name == MODE else 0.0 for name in dbc.app_signals(COMMAND)}


def duration_s(args: argparse.Namespace, config: Config) -> float:
    """The run's length: --duration, or --repeat laps of the drive cycle, or the scenario's."""
    if getattr(args, "repeat", None):
        return float(args.repeat * DriveCycle(config.scenario.drive_cycle).lap_s)
    return float(args.duration if args.duration is not None else config.scenario.duration_s)


def run_laps(args: argparse.Namespace, config: Config, dbc: Dbc,
             faults: Plan | None) -> int:
    """How many laps of the drive cycle the run makes; ConfigError (one line, at start-up)
    if it repeats a cycle that cannot be repeated, or a fault plan longer than a lap."""
    where = str(Path(config.folder) / "scenario.yaml")
    laps = check_laps(config.scenario.drive_cycle, duration_s(args, config),
                      dbc.control_period_ns / 1e9, where)
    lap_s = DriveCycle(config.scenario.drive_cycle).lap_s
    if laps > 1 and faults is not None and faults.end > lap_s:
        raise ConfigError(f"{faults.path}: the plan ends at {faults.end:g} s, after the "
                          f"{lap_s:g} s lap it is replayed in (a run of {laps} laps)")
    return laps


class Cyclic:
    """A cyclic frame's absolute deadlines: due at 0, p, 2p ... of whatever time it is fed."""

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self.next_ns = 0

    def due(self, now_ns: int) -> bool:
        if now_ns < self.next_ns:
            return False
        # Skip deadlines missed while stalled: a cyclic frame is not sent in a burst.
        self.next_ns += max(1, (now_ns - self.next_ns) // self.period_ns + 1) * self.period_ns
        return True


def jsonable(value: Any) -> Any:
    """NaN and infinity become null, so the summary is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    return value


def write_summary(path: Path | None, summary: Mapping[str, Any]) -> None:
    if path is not None:
        path.write_text(json.dumps(jsonable(dict(summary)), indent=2) + "\n", encoding="utf-8")


def run_to_summary(started: Started, loop: Callable[[], None],
                   summary: Callable[[], dict[str, Any]], path: Path | None,
                   report: Callable[[dict[str, Any]], None]) -> int:
    """Run a node's loop; however it ends, tell how (an event), close the bus and the log,
    then write and report the summary. Returns 0, or EXIT_SAFE_STATE (3) when the run ended
    in the node's safe state; a stop or an error propagates once the summary is out.

    The summary records how far the run got and what ended it (`summary()` says whether the
    node is in its safe state: `ended_in_safe_state`), so a failed or interrupted node still
    leaves its figures behind.
    """
    error: str | None = None
    status = EXIT_OK
    try:
        loop()
    except Stopped as exc:
        error, status = str(exc), exc.status
        started.events.emit(Kind.STOPPED, "run", f"stopped by {exc.name}",
                            f"summary written, log closed (exit status {status})")
        raise
    except BaseException as exc:
        error, status = f"{type(exc).__name__}: {exc}", -1  # main_guard's status
        raise
    finally:
        result = summary()
        safe = bool(result.get("ended_in_safe_state"))
        if status == EXIT_OK and safe:
            status = EXIT_SAFE_STATE
            started.events.emit(Kind.ENDED, "run", "ended in the safe state",
                                f"exit status {EXIT_SAFE_STATE}", conditions=("safe_state",),
                                failed=True)
        result.update(error=error, exit_status=None if status < 0 else status,
                      **started.event_log.summary())
        started.close({"exit_status": result["exit_status"], "error": error,
                       "ended_in_safe_state": safe,
                       "event_counts": result["event_counts"]})
        write_summary(path, result)
        report(result)
    return status


def timing_line(t: Mapping[str, Any]) -> str:
    """'N steps, lateness p50/p99/max, overruns' (the ECU's: response times; the rate when
    nothing was paced)."""
    if t.get("lateness_p50_us") is None:
        rate = t.get("steps_per_s")
        return f"{plural(t['steps'], 'step')}, not paced (lockstep), {rate or 0:.0f} steps/s"
    if t.get("paced") is False:  # a lockstep ECU: how fast it answered, against no deadline
        return (f"{plural(t['steps'], 'step')}, response p50 {t['lateness_p50_us']:.0f} us, "
                f"p99 {t['lateness_p99_us']:.0f} us, max {t['lateness_max_us']:.0f} us "
                "(lockstep: no deadline, so no overruns)")
    what = "response" if "response_p99_us" in t else "lateness"  # the ECU's is its answers'
    return (f"{plural(t['steps'], 'step')}, {what} p50 {t['lateness_p50_us']:.0f} us, "
            f"p99 {t['lateness_p99_us']:.0f} us, max {t['lateness_max_us']:.0f} us, "
            f"overruns {t['overruns']}{_first_second(t)}")


def _first_second(t: Mapping[str, Any]) -> str:
    """' (96 in the first second)': start-up's share of the overruns, when it has one."""
    first = t.get("overruns_first_s")
    return f" ({first} in the first second)" if first and t.get("overruns") else ""
