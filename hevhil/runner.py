"""`hevhil run`: the HIL run, the plant and the ECU as two child processes over CAN.

The runner starts `python -m ecu_node` then `python -m plant_node` with the same bus flags in
one process group of their own, relays their output to stderr (stdout stays for --json),
watches both, and collects their JSON summaries into one. With no bus flags and no
CAN_INTERFACE/CAN_CHANNEL, a udp_multicast run gets a free port of its own so parallel runs
on one host cannot cross-talk. A node that fails or dies stops the other and the run exits 1;
Ctrl-C or SIGTERM stops both (SIGTERM to the group, SIGKILL after a grace period).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import IO, Any

from hevhil import bus as hbus
from hevhil.nodes import (
    CASES,
    CLOCKS,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    Stopped,
    jsonable,
    seconds,
)
from hevhil.recording import add_log_argument

POLL_S = 0.05
GRACE_S = 3.0
METRIC_KEYS = ("friction_loss_kj", "max_jerk", "max_velocity_error_pct", "slip_start_s",
               "slip_end_s")


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """`hevhil run`'s flags: the nodes' bus flags and run options, plus --json/--timeout."""
    hbus.add_bus_arguments(parser)
    parser.add_argument("--case", choices=CASES, default="III")
    parser.add_argument("--clock", choices=CLOCKS, default="realtime")
    parser.add_argument("--duration", type=seconds, metavar="S",
                        help="run length (default: the scenario's duration_s)")
    parser.add_argument("--config", type=Path, metavar="DIR",
                        help="folder with vehicle/scenario/controllers.yaml")
    parser.add_argument("--dbc", type=Path, metavar="FILE", help="DBC file")
    parser.add_argument("--peer-timeout", type=seconds, default=10.0, metavar="S",
                        help="how long a node waits for the other (default: %(default)s)")
    parser.add_argument("--timeout", type=seconds, metavar="S",
                        help="stop the run after this wall time (default: 120 + 20 x duration)")
    parser.add_argument("--json", action="store_true", help="print one JSON object at the end")
    add_log_argument(parser)


def node_arguments(args: argparse.Namespace, port: int | None) -> list[str]:
    """The flags both children get, rebuilt from the parsed namespace."""
    argv: list[str] = []
    for flag, dest in (("--interface", "interface"), ("--channel", "channel"),
                       ("--bitrate", "bitrate")):
        if getattr(args, dest, None) is not None:
            argv += [flag, str(getattr(args, dest))]
    kwargs = dict(getattr(args, "bus_kwargs", None) or {})
    if port is not None:
        kwargs["port"] = port
    if kwargs:
        argv += ["--bus-kwargs", *(f"{k}={v}" for k, v in kwargs.items())]
    argv += ["--case", args.case, "--clock", args.clock, "--peer-timeout", str(args.peer_timeout)]
    for flag, dest in (("--duration", "duration"), ("--config", "config"), ("--dbc", "dbc")):
        if getattr(args, dest, None) is not None:
            argv += [flag, str(getattr(args, dest))]
    return argv


def _log_arguments(args: argparse.Namespace, node: str) -> list[str]:
    """The plant records the run: it sends its frames and receives every ECU frame."""
    return ["--log", str(args.log)] if node == "plant_node" and args.log else []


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


class Children:
    """The two node processes in one process group, their output relayed line by line."""

    def __init__(self) -> None:
        self.procs: dict[str, subprocess.Popen] = {}
        self._relays: list[threading.Thread] = []

    def start(self, name: str, argv: list[str]) -> None:
        group = next(iter(self.procs.values())).pid if self.procs else 0
        proc = subprocess.Popen([sys.executable, "-m", name, *argv], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, process_group=group)
        self.procs[name] = proc
        relay = threading.Thread(target=_relay, args=(proc.stdout,), daemon=True)
        relay.start()
        self._relays.append(relay)

    def failed(self) -> tuple[str, int] | None:
        """The first child that exited non-zero, with its status."""
        for name, proc in self.procs.items():
            if proc.poll() not in (None, 0):
                return name, proc.returncode
        return None

    def done(self) -> bool:
        return all(proc.poll() == 0 for proc in self.procs.values())

    def stop(self) -> None:
        """SIGTERM to the group, SIGKILL to whatever is left after the grace period."""
        alive = [p for p in self.procs.values() if p.poll() is None]
        if alive:
            _signal_group(next(iter(self.procs.values())).pid, signal.SIGTERM)
        deadline = time.monotonic() + GRACE_S
        for proc in alive:
            try:
                proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for relay in self._relays:
            relay.join(1.0)
        for proc in self.procs.values():
            if proc.stdout is not None:
                proc.stdout.close()


def _signal_group(pgid: int, signum: int) -> None:
    try:
        os.killpg(pgid, signum)
    except ProcessLookupError:
        pass


def _relay(stream: IO[str] | None) -> None:
    if stream is not None:
        for line in stream:
            print(line.rstrip("\n"), file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    """Start both nodes, wait for them, print one summary; non-zero if a node failed."""
    port = private_port(args)
    print(f"hevhil run: {run_bus_line(args, port)}", file=sys.stderr)
    previous = signal.signal(signal.SIGTERM, _raise_stopped)
    children = Children()
    with tempfile.TemporaryDirectory(prefix="hevhil-run-") as folder:
        summaries = {name: Path(folder) / f"{name}.json" for name in ("ecu_node", "plant_node")}
        try:
            for name, path in summaries.items():  # the ECU first: it answers the plant
                children.start(name, [*node_arguments(args, port), "--summary", str(path),
                                      *_log_arguments(args, name)])
            status = _watch(children, _timeout(args))
        except (KeyboardInterrupt, Stopped):
            print("hevhil run: interrupted, stopping both nodes", file=sys.stderr)
            status = EXIT_INTERRUPTED
        finally:
            children.stop()
            signal.signal(signal.SIGTERM, previous)
        if status != EXIT_OK:
            return status
        result = combine(args.case, {n: _read(p) for n, p in summaries.items()})
    print(json.dumps(jsonable(result), indent=2) if args.json else render(result))
    return EXIT_OK


def _raise_stopped(signum: int, _frame: object) -> None:
    raise Stopped(signal.Signals(signum).name)


def _timeout(args: argparse.Namespace) -> float:
    if args.timeout is not None:
        return args.timeout
    return 120.0 + 20.0 * (args.duration if args.duration is not None else 30.0)


def _watch(children: Children, timeout_s: float) -> int:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        failure = children.failed()
        if failure is not None:
            name, code = failure
            how = f"was killed by {signal.Signals(-code).name}" if code < 0 else \
                f"exited with status {code}"
            print(f"hevhil run: {name} {how}; stopping the other node", file=sys.stderr)
            return EXIT_FAILED
        if children.done():
            return EXIT_OK
        time.sleep(POLL_S)  # polling child processes, not waiting on a result
    print(f"hevhil run: timed out after {timeout_s:g} s; stopping both nodes", file=sys.stderr)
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
        lines.append("  (a node missed the other's frames for 3 cycles: this host did not keep "
                     "the 2 ms loop, see the overruns; --clock lockstep gives the figures "
                     "without wall-clock timing)")
    return "\n".join(lines)


def timing_line(t: dict[str, Any]) -> str:
    """'N steps, lateness p50/p99/max, overruns' (or the rate when nothing was paced)."""
    if t.get("lateness_p50_us") is None:
        rate = t.get("steps_per_s")
        return f"{t['steps']} steps, not paced (lockstep), {rate or 0:.0f} steps/s"
    return (f"{t['steps']} steps, lateness p50 {t['lateness_p50_us']:.0f} us, "
            f"p99 {t['lateness_p99_us']:.0f} us, max {t['lateness_max_us']:.0f} us, "
            f"overruns {t['overruns']}")
