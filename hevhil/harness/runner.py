"""`hevhil run`: the HIL run, the plant and the ECU as two child processes over CAN.

The runner starts `python -m ecu_node` then `python -m plant_node` in one process group of
their own (`hevhil.harness.supervisor`), relays their output to stderr (stdout stays for --json),
watches both, and collects their JSON summaries into one, their events merged in time order.
Both nodes get every flag of the run as it was typed: `hevhil run` takes the nodes' own parent
parser (`node_cli.node_flags`) and forwards all but its own few flags (--timeout, --json,
--summary, --log), so a node flag added here needs nothing here. With no bus flags and no
CAN_INTERFACE/CAN_CHANNEL, a udp_multicast run gets a free port of its own so parallel runs on
one host cannot cross-talk.

Its exit status is the nodes' (node_cli): 0 done, 3 done in a safe state (either node), 1 a
node failed or died (the other is stopped), 2 bad input (also a node that found another
bench on its bus, `hevhil.canio.own_frames`); SIGINT or SIGTERM stops both (SIGTERM
to the group, SIGKILL after a grace period), prints the summary they wrote and exits 130 or
143.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import tempfile
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hevhil.canio import bus as hbus
from hevhil.canio import live_runs
from hevhil.canio.recording import add_log_argument
from hevhil.console import plural
from hevhil.harness.supervisor import Group, module_argv
from hevhil.harness.warm import warm_up_saying
from hevhil.protocol.receiver import TIMEOUT_CYCLES
from hevhil.runtime import metrics, stop
from hevhil.runtime.node_cli import EXIT_FAILED, EXIT_OK, EXIT_SAFE_STATE, EXIT_USAGE, seconds
from hevhil.runtime.nodes import PLANT_PERIOD_NS, jsonable, timing_line
from hevhil.runtime.stop import Stopped

NODES = ("ecu_node", "plant_node")  # in start order: the ECU first, it answers the plant
METRIC_KEYS = ("friction_loss_kj", "max_jerk", "max_velocity_error_pct", "slip_start_s",
               "slip_end_s")

log = logging.getLogger(__name__)


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """`hevhil run`'s own flags, beside the nodes' (which it forwards)."""
    own = parser.add_argument_group("hevhil run")
    own.add_argument("--timeout", type=seconds, metavar="S",
                     help="stop the run after this wall time (default: 120 + 20 x duration)")
    own.add_argument("--json", action="store_true", help="print one JSON object at the end")
    own.add_argument("--summary", type=Path, metavar="FILE",
                     help="write that JSON object to FILE as well")
    add_log_argument(own)


def forwarded(tokens: Sequence[str], port: int | None = None) -> list[str]:
    """The tokens of `hevhil run` both nodes get: all but its own flags, as typed, and the
    run's private port when it has one."""
    own = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    add_run_arguments(own)
    _, rest = own.parse_known_args(list(tokens))
    return rest if port is None else [*rest, "--bus-kwargs", f"port={port}"]


def private_port(args: argparse.Namespace) -> int | None:
    """A free port when nothing about the bus was asked for and it resolves to multicast."""
    asked = any(getattr(args, d, None) for d in ("interface", "channel", "bus_kwargs"))
    asked = asked or bool(os.environ.get("CAN_INTERFACE") or os.environ.get("CAN_CHANNEL"))
    if asked or hbus.resolve(args)["interface"] != "udp_multicast":
        return None
    return hbus.free_udp_port()


def run_bus_line(args: argparse.Namespace, port: int | None) -> str:
    """The bus both nodes will use, with the network interface its frames go out on."""
    config = hbus.resolve(args)
    if port is not None:
        config["port"] = port
    private = f"; port {port} is this run's own" if port is not None else ""
    return hbus.describe(config) + private


def watch_line(args: argparse.Namespace, port: int | None) -> str:
    """The commands that watch this run from another terminal, ready to paste."""
    flags = live_runs.watch_flags(args, port)
    return (f"watch it from another terminal: {live_runs.command('monitor', flags)}  (or: "
            f"{live_runs.command('dump', flags, '--decode', '--count', '20')})")


_RELAYED = threading.Lock()


def _relay(line: str) -> None:
    """A node's line, as the node wrote it (it names itself): whole, though both nodes' lines
    come from two reader threads."""
    with _RELAYED:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()


def run(args: argparse.Namespace, tokens: Sequence[str], duration_s: float | None = None) -> int:
    """Start both nodes with `tokens` (the run's flags as typed), wait for them, print one
    summary (also when stopped, or when a node failed: what the nodes wrote); the exit
    status as the module docstring says."""
    port = private_port(args)
    node_argv = forwarded(tokens, port)
    warm_up_saying(log.info)  # before the nodes, whose peer time-outs a compile would outlast
    log.info("%s", run_bus_line(args, port))
    log.info("%s", watch_line(args, port))
    group = Group()
    with stop.taken() as request, tempfile.TemporaryDirectory(prefix="hevhil-run-") as folder, \
            live_runs.announced(args, port):
        summaries = {name: Path(folder) / f"{name}.json" for name in NODES}
        try:
            for name, path in summaries.items():
                recorded = ["--log", str(args.log)] if name == "plant_node" and args.log else []
                group.start(name, module_argv(name, *node_argv, "--summary", str(path),
                                              *recorded), on_line=_relay)
            status = _watch(group, _timeout(args, duration_s), request.check)
        except Stopped as exc:
            log.info("stopped by %s, stopping both nodes", exc.name)
            status = exc.status
        finally:
            group.stop()
        found = {n: _read(p) for n, p in summaries.items() if p.is_file()}
    if not found:
        return status
    result = combine(args.case, found)
    result["exit_status"] = status
    text = json.dumps(jsonable(result), indent=2)
    if args.summary is not None:
        args.summary.write_text(text + "\n", encoding="utf-8")
    print(text if args.json else render(result))
    return status


def _timeout(args: argparse.Namespace, duration_s: float | None) -> float:
    if args.timeout is not None:
        return float(args.timeout)
    return 120.0 + 20.0 * (duration_s or args.duration or 30.0)


def _watch(group: Group, timeout_s: float, on_poll: Any) -> int:
    """Wait for both nodes; a node that ended in its safe state (3) is done, not failed."""
    ended = (EXIT_OK, EXIT_SAFE_STATE)
    outcome = group.watch(timeout_s, on_poll, ok=ended)
    if outcome == "done":
        codes = [child.poll() for child in group.children.values()]
        return EXIT_SAFE_STATE if EXIT_SAFE_STATE in codes else EXIT_OK
    failure = group.failed(ended)
    if failure is not None:
        name, code = failure
        how = f"was killed by {signal.Signals(-code).name}" if code < 0 else \
            f"exited with status {code}"
        log.info("%s %s; stopping the other node", name, how)
        if code == EXIT_USAGE:  # bad input a node found once running: another bench on the bus
            return EXIT_USAGE
    else:
        log.info("timed out after %g s; stopping both nodes", timeout_s)
    return EXIT_FAILED


def _read(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text(encoding="utf-8"))


def combine(case: str, summaries: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """One result: the keys of `hevhil simulate --json`, then each node's timing, bus counters,
    safety record, in-line fault counts, laps, and both nodes' events in time order. A node
    that left no summary (it was killed) is missing from it."""
    plant, ecu = summaries.get("plant_node", {}), summaries.get("ecu_node", {})
    events = sorted([*plant.get("events", []), *ecu.get("events", [])],
                    key=lambda e: e.get("wall_utc") or "")
    return {"case": case, **plant.get("metrics", {}), "clock": plant.get("clock"),
            "tracking": plant.get("tracking", {}), "plant_final": plant.get("final", {}),
            "plant_timing": plant.get("timing"), "ecu_timing": ecu.get("timing"),
            "plant_bus": plant.get("bus"), "ecu_bus": ecu.get("bus"),
            "plant_safety": plant.get("safety"), "ecu_safety": ecu.get("safety"),
            "plant_faults": plant.get("faults"), "ecu_faults": ecu.get("faults"),
            "ecu_diagnostics": ecu.get("diagnostics"),
            "plant_laps": plant.get("laps"), "ecu_laps": ecu.get("laps"),
            "plant_steps": plant.get("plant_steps"), "ecu_control_steps": ecu.get("control_steps"),
            "ended_in_safe_state": {node: s.get("ended_in_safe_state")
                                    for node, s in (("plant", plant), ("ecu", ecu)) if s},
            "events": events,
            "event_counts": {node: s.get("event_counts", {})
                             for node, s in (("plant", plant), ("ecu", ecu)) if s}}


def render(result: dict[str, Any]) -> str:
    """The human summary: the metrics, each node's timing and safety, events, laps."""
    lines = [f"hevhil run: case {result['case']}, {result['clock']} clock"]
    for key in METRIC_KEYS:
        value = result.get(key)
        shown = "n/a" if value is None or math.isnan(value) else f"{value:.4g}"
        lines.append(f"  {key:<24} {shown}")
    track = result.get("tracking", {})
    if track:
        lines.append(f"  {'max_speed_error_kmh':<24} {track['max_speed_error_kmh']:.3g}")
    went_safe = False
    for node in ("plant", "ecu"):
        if result.get(f"{node}_timing") is None:
            lines.append(f"  {node}: no summary (the node did not write one)")
            continue
        lines.append(f"  {node} timing: {timing_line(result[f'{node}_timing'])}")
        entries = (result.get(f"{node}_safety") or {}).get("safe_entries")
        if entries:
            lines.append(f"  {node} safety: entered its safe state "
                         f"{plural(entries, 'time')}")
            went_safe = True
        if (result.get("ended_in_safe_state") or {}).get(node):
            lines.append(f"  {node} safety: ENDED IN ITS SAFE STATE")
    if any(_missing(result.get(key)) for key in ("slip_start_s",)) and result.get("plant_steps"):
        lines.append("  (" + metrics.no_slip_reason(
            result["case"], result["plant_steps"] * PLANT_PERIOD_NS / 1e9) + ")")
    fault_lines, faulted = _fault_lines(result)
    lines.extend(fault_lines)
    lines.extend(_events_lines(result))
    lines.extend(_laps_lines(result))
    overran = any((result.get(f"{node}_timing") or {}).get("overruns") for node in ("plant", "ecu"))
    host_late = went_safe and overran and result.get("clock") == "realtime"
    if went_safe and faulted:
        also = "; with overruns too, some may be this host's timing" if host_late else ""
        lines.append(f"  (the safe states follow the faults above{also}: the events say which "
                     "message and when)")
    elif host_late:
        period_ms = result["ecu_timing"]["period_us"] / 1000  # the ECU's: the control period
        lines.append(f"  (a node missed the other's frames for {TIMEOUT_CYCLES} cycles: this "
                     f"host did not keep the {period_ms:g} ms loop, see the overruns; --clock "
                     "lockstep gives the figures without wall-clock timing)")
    status = result.get("exit_status")
    if status not in (None, EXIT_OK):
        lines.append(f"  exit status {status}")
    return "\n".join(lines)


# What a receiver counts as a rejected frame, then what it counts beside (receiver.py)
REJECTED = ("crc", "dlc", "range", "value_table", "repeated", "wrong_sequence")
BESIDE = (("frames_lost", "frames lost"), ("timeout", "timeouts"))


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _fault_lines(result: dict[str, Any]) -> tuple[list[str], bool]:
    """Per node: the in-line faults it applied, and the frames it rejected per message and
    kind (with frames lost, timeouts and junk datagrams): what a fault run did; and whether
    there was a fault (an in-line one, a rejected frame), not only frames missed."""
    lines, faulted = [], False
    for node in ("plant", "ecu"):
        faults = result.get(f"{node}_faults") or {}
        by_message = faults.get("by_message") or {}
        if by_message:
            done = "; ".join(f"{name} " + ", ".join(f"{kind} {n}" for kind, n in kinds.items())
                             for name, kinds in by_message.items())
            lines.append(f"  {node} in-line faults: {done}")
            faulted = True
        bus = result.get(f"{node}_bus") or {}
        told, rejected = [], False
        for name, counts in (bus.get("messages") or {}).items():
            rejected = rejected or any(counts.get(kind) for kind in REJECTED)
            parts = [f"{kind} {counts[kind]}" for kind in REJECTED if counts.get(kind)]
            parts += [f"{label} {counts[key]}" for key, label in BESIDE if counts.get(key)]
            if parts:
                told.append(f"{name} {', '.join(parts)}")
        junk = [f"{kind} datagrams {n}" for kind, n in (bus.get("receive_errors") or {}).items()
                if n]
        if told or junk:
            what = "rejected" if rejected or junk else "missed"  # lost frames, timeouts only
            lines.append(f"  {node} {what}: {'; '.join(told + junk)}")
            faulted = faulted or what == "rejected"
    return lines, faulted


def _events_lines(result: dict[str, Any]) -> list[str]:
    counts = result.get("event_counts") or {}
    told = [f"{node} " + ", ".join(f"{kind} {n}" for kind, n in kinds.items())
            for node, kinds in counts.items() if kinds]
    return [f"  events: {'; '.join(told)}"] if told else []


def _laps_lines(result: dict[str, Any]) -> list[str]:
    laps = (result.get("plant_laps") or {}).get("laps") or []
    if len(laps) < 2:
        return []
    worst = max((lap.get("lateness") or {}).get("lateness_max_us", 0) for lap in laps)
    start, end = (result["plant_laps"].get(k) for k in ("rss_start_kib", "rss_end_kib"))
    memory = f", RSS {start / 1024:.1f} -> {end / 1024:.1f} MiB" if start and end else ""
    return [f"  laps: {len(laps)} of {result['plant_laps']['lap_s']:g} s, worst step "
            f"{worst / 1e3:.1f} ms late{memory}"]
