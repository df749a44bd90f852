"""`hevhil run`: the HIL run, the plant and the ECU as two child processes over CAN.

The runner starts `python -m ecu_node` then `python -m plant_node` in one process group of
their own (`hevhil.harness.supervisor`), relays their output to stderr (stdout stays for --json),
watches both, and collects their JSON summaries into one. Both nodes get every flag of the
run as it was typed: `hevhil run` takes the nodes' own parent parser (`node_cli.node_flags`)
and forwards all but its own few flags (--timeout, --json, --log), so a node flag added there
needs nothing here. With no bus flags and no CAN_INTERFACE/CAN_CHANNEL, a udp_multicast run
gets a free port of its own so parallel runs on one host cannot cross-talk. A node that fails
or dies stops the other and the run exits 1; Ctrl-C or SIGTERM stops both (SIGTERM to the
group, SIGKILL after a grace period).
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
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

from hevhil.canio import bus as hbus
from hevhil.canio.recording import add_log_argument
from hevhil.harness.supervisor import Group, module_argv
from hevhil.protocol.receiver import TIMEOUT_CYCLES
from hevhil.runtime.node_cli import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, Stopped, seconds
from hevhil.runtime.nodes import jsonable, timing_line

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


def _relay(line: str) -> None:
    """A node's line, as the node wrote it (it names itself)."""
    print(line, file=sys.stderr, flush=True)


def run(args: argparse.Namespace, tokens: Sequence[str]) -> int:
    """Start both nodes with `tokens` (the run's flags as typed), wait for them, print one
    summary; non-zero if a node failed."""
    port = private_port(args)
    node_argv = forwarded(tokens, port)
    log.info("%s", run_bus_line(args, port))
    previous = signal.signal(signal.SIGTERM, _raise_stopped)
    group = Group()
    with tempfile.TemporaryDirectory(prefix="hevhil-run-") as folder:
        summaries = {name: Path(folder) / f"{name}.json" for name in NODES}
        try:
            for name, path in summaries.items():
                recorded = ["--log", str(args.log)] if name == "plant_node" and args.log else []
                group.start(name, module_argv(name, *node_argv, "--summary", str(path),
                                              *recorded), on_line=_relay)
            status = _watch(group, _timeout(args))
        except (KeyboardInterrupt, Stopped):
            log.info("interrupted, stopping both nodes")
            status = EXIT_INTERRUPTED
        finally:
            group.stop()
            signal.signal(signal.SIGTERM, previous)
        if status != EXIT_OK:
            return status
        result = combine(args.case, {n: _read(p) for n, p in summaries.items()})
    print(json.dumps(jsonable(result), indent=2) if args.json else render(result))
    return EXIT_OK


def _raise_stopped(signum: int, _frame: FrameType | None) -> None:
    raise Stopped(signal.Signals(signum).name)


def _timeout(args: argparse.Namespace) -> float:
    if args.timeout is not None:
        return float(args.timeout)
    return 120.0 + 20.0 * (args.duration if args.duration is not None else 30.0)


def _watch(group: Group, timeout_s: float) -> int:
    outcome = group.watch(timeout_s)
    if outcome == "done":
        return EXIT_OK
    failure = group.failed()
    if failure is not None:
        name, code = failure
        how = f"was killed by {signal.Signals(-code).name}" if code < 0 else \
            f"exited with status {code}"
        log.info("%s %s; stopping the other node", name, how)
    else:
        log.info("timed out after %g s; stopping both nodes", timeout_s)
    return EXIT_FAILED


def _read(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text(encoding="utf-8"))


def combine(case: str, summaries: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """One result: the keys of `hevhil simulate --json`, then each node's timing, bus counters,
    safety record and in-line fault counts."""
    plant, ecu = summaries["plant_node"], summaries["ecu_node"]
    return {"case": case, **plant.get("metrics", {}), "clock": plant["clock"],
            "tracking": plant.get("tracking", {}), "plant_final": plant.get("final", {}),
            "plant_timing": plant["timing"],
            "ecu_timing": ecu["timing"], "plant_bus": plant["bus"], "ecu_bus": ecu["bus"],
            "plant_safety": plant.get("safety"), "ecu_safety": ecu.get("safety"),
            "plant_faults": plant.get("faults"), "ecu_faults": ecu.get("faults")}


def render(result: dict[str, Any]) -> str:
    """The human summary: the metrics, then each node's timing on one line."""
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
        lines.append(f"  {node} timing: {timing_line(result[f'{node}_timing'])}")
        entries = (result.get(f"{node}_safety") or {}).get("safe_entries")
        if entries:
            lines.append(f"  {node} safety: entered its safe state {entries} time(s)")
            went_safe = True
    overran = any((result.get(f"{node}_timing") or {}).get("overruns") for node in ("plant", "ecu"))
    if went_safe and overran and result.get("clock") == "realtime":
        period_ms = result["ecu_timing"]["period_us"] / 1000  # the ECU's: the control period
        lines.append(f"  (a node missed the other's frames for {TIMEOUT_CYCLES} cycles: this "
                     f"host did not keep the {period_ms:g} ms loop, see the overruns; --clock "
                     "lockstep gives the figures without wall-clock timing)")
    return "\n".join(lines)
