"""`hevhil inject [bus flags] --plan FILE`: a third node that puts faults on the bus.

It can only add frames (see hevhil.runtime.fault_plan for what each action means on a bus). While
the plan runs it also watches the DBC's cyclic messages, and reports per step how many frames
it sent and, for the step's window, each cyclic message's rate against its DBC cycle time:
the figure that tells whether a flood starved the nodes.

The main thread runs on absolute 1 ms deadlines; the Notifier thread only queues frames.
Frames the injector sent come back to it on udp_multicast; it recognises them by content.
It receives only the DBC's IDs (a kernel filter on udp_multicast, see hevhil.canio.udp_filter).
"""

from __future__ import annotations

import argparse
import collections
import json
import logging
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import can

from hevhil.canio import bus as hbus
from hevhil.canio import live_runs, multicast_scope
from hevhil.canio.inbox import Inbox
from hevhil.console import plural
from hevhil.errors import BusError, ConfigError
from hevhil.protocol.dbc import Dbc, load_dbc
from hevhil.runtime.clock import Pacer
from hevhil.runtime.fault_plan import Plan, Step, StepActions, load_plan

TICK_NS = 1_000_000  # the injector's own pace
log = logging.getLogger(__name__)
TAIL_S = 0.2  # keep watching a little after the last step
MIN_CYCLES = 5  # a message's rate is given for windows at least this many of its cycles long


def add_inject_arguments(parser: argparse.ArgumentParser) -> None:
    hbus.add_bus_arguments(parser)
    parser.add_argument("--plan", type=Path, required=True, metavar="FILE",
                        help="YAML fault plan (see faults/*.yaml)")
    parser.add_argument("--dbc", type=Path, metavar="FILE", help="DBC (default: the shipped one)")
    parser.add_argument("--wait-for", metavar="MESSAGE",
                        help="arm, and start the plan's clock at the first frame of MESSAGE "
                             "(e.g. PLANT_Speeds: t = 0 is the run's start)")
    parser.add_argument("--wait-timeout", type=float, default=60.0, metavar="S",
                        help="how long to wait for --wait-for (default: %(default)s)")
    parser.add_argument("--summary", type=Path, metavar="FILE", help="write a JSON summary")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


class Injector:
    """Runs a plan on an open bus: `run()` then `summary()`."""

    def __init__(self, plan: Plan, dbc: Dbc, bus: can.BusABC, inbox: Inbox,
                 junk_to: tuple[str, int, str] | None) -> None:
        self.plan, self.dbc, self.bus, self.inbox = plan, dbc, bus, inbox
        self.junk_to = junk_to
        self.sent: collections.Counter[int] = collections.Counter()  # by step index
        self.send_errors = 0
        self._arrivals: dict[int, list[float]] = collections.defaultdict(list)
        self._mine: collections.Counter = collections.Counter()  # (id, data) sent, not yet seen
        self._late: list[tuple[float, can.Message, int]] = []
        self._actions = StepActions(plan, dbc, on_bus=True)
        self._by_id = {m.frame_id: m for m in dbc.db.messages}
        self._t0_ns = 0
        self.t0_unix = 0.0
        self._junk = multicast_scope.sender(junk_to[2]) if junk_to else None

    def run(self) -> None:
        pacer = Pacer(TICK_NS)
        pacer.start()
        self._t0_ns = pacer.t0_ns
        self.t0_unix = time.time()  # the plan's t = 0 on the clock frame logs carry
        end_tick = int((self.plan.end + TAIL_S) * 1000)
        for tick in range(end_tick + 1):
            pacer.wait()
            t_s = tick / 1000.0
            self._drain()
            for step in self.plan.steps:
                if step.action in ("flood", "junk") and step.active(t_s):
                    self._burst(step, t_s)
            for _due, frame, index in [x for x in self._late if x[0] <= t_s]:
                self._send(frame, index)
            self._late = [x for x in self._late if x[0] > t_s]
        if self._junk is not None:
            self._junk.close()

    def _drain(self) -> None:
        for arrived, msg in self.inbox.drain():
            key = (msg.arbitration_id, bytes(msg.data))
            if self._mine[key]:
                self._mine[key] -= 1  # our own frame, echoed back
                continue
            if not msg.is_extended_id and msg.arbitration_id in self._by_id:
                # Windows by arrival, not by tick: a starved injector catches up late ticks.
                t_frame = (arrived - self._t0_ns) / 1e9
                self._arrivals[msg.arbitration_id].append(t_frame)
                self._react(msg, t_frame)

    def _react(self, msg: can.Message, t_s: float) -> None:
        name = self._by_id[msg.arbitration_id].name
        for step in self.plan.steps:
            if not step.active(t_s) or step.args.get("message") != name:
                continue
            effect = self._actions.apply(step, msg)
            if effect.late is not None:
                self._late.append((t_s + effect.delay_ms / 1000.0, effect.late, step.index))
            if effect.frame is not None:
                self._send(effect.frame, step.index)

    def _burst(self, step: Step, t_s: float) -> None:
        """Catch up to rate_hz x elapsed frames (a late tick sends a bigger burst)."""
        owed = int((t_s - step.at + 0.001) * step.args["rate_hz"]) - self.sent[step.index]
        for _ in range(max(0, owed)):
            if step.action == "flood":
                data = bytes(step.args["dlc"])
                self._send(can.Message(arbitration_id=step.args["id"], data=data,
                                       is_extended_id=False), step.index)
            else:
                self._send_junk(step)

    def _send(self, frame: can.Message, index: int) -> None:
        try:
            self.bus.send(frame)
        except can.CanError:
            self.send_errors += 1  # a full socket buffer: the flood outran the kernel
            return
        self._mine[(frame.arbitration_id, bytes(frame.data))] += 1
        self.sent[index] += 1

    def _send_junk(self, step: Step) -> None:
        assert self._junk is not None and self.junk_to is not None
        try:
            self._junk.sendto(b"\xc1" + os.urandom(step.args["size"] - 1), self.junk_to[:2])
            self.sent[step.index] += 1
        except OSError:
            self.send_errors += 1

    def summary(self) -> dict[str, Any]:
        """Per step: frames sent, and each cyclic message's rate in the step's window over its
        DBC rate; `baseline` is the same before the first step (the quiet lead-in)."""
        steps = [{"index": s.index, "action": s.action, "at": s.at, "for": s.duration,
                  **s.args, "sent": self.sent[s.index], "rate_ratio": self._rates(s.at, s.end)}
                 for s in self.plan.steps]
        first = min(s.at for s in self.plan.steps)
        return {"plan": str(self.plan.path), "t0_unix": self.t0_unix,
                "baseline": self._rates(0.0, first),
                "steps": steps, "send_errors": self.send_errors,
                "receive_errors": dict(self.inbox.errors)}

    def _rates(self, start: float, end: float) -> dict[str, float]:
        arrivals = {self._by_id[frame_id].name: times for frame_id, times in self._arrivals.items()}
        return rate_ratios(arrivals, self.dbc.cycle_ms, start, end)


def rate_ratios(arrivals: Mapping[str, Sequence[float]], cycle_ms: Mapping[str, int],
                start: float, end: float) -> dict[str, float]:
    """Frames seen in [start, end) over what the DBC cycle time promises, per message whose
    cycle fits the window MIN_CYCLES times (a 1 s heartbeat says nothing in 0.5 s)."""
    window_ms, rates = (end - start) * 1000.0, {}
    for name in sorted(arrivals):
        if window_ms < MIN_CYCLES * cycle_ms[name]:
            continue
        seen = sum(1 for t in arrivals[name] if start <= t < end)
        rates[name] = round(seen * cycle_ms[name] / window_ms, 3)
    return rates


def junk_target(config: dict[str, Any], plan: Plan) -> tuple[str, int, str] | None:
    """(group, port, network interface) junk datagrams go to; a junk step on another bus
    interface is a ConfigError."""
    if not any(s.action == "junk" for s in plan.steps):
        return None
    if config["interface"] != "udp_multicast":
        raise ConfigError(f"{plan.path}: junk datagrams need the udp_multicast interface, "
                          f"not {config['interface']}")
    return (str(config["channel"]), int(config.get("port", hbus.MULTICAST_PORT)),
            str(config[hbus.MULTICAST_INTERFACE]))


def run_inject(args: argparse.Namespace) -> int:
    dbc = load_dbc(args.dbc)
    plan = load_plan(args.plan, dbc, "bus")
    # no bus asked for: the one run on this host; armed (--wait-for), the run may start later
    live_runs.follow_announced(args, "inject", args.wait_timeout if args.wait_for else 0.0)
    target = junk_target(hbus.resolve(args), plan)
    # It watches and answers DBC messages only: its own flood of a foreign ID stays in the kernel.
    bus, description = hbus.open_bus(args, [m.frame_id for m in dbc.db.messages])
    inbox = Inbox()
    notifier = can.Notifier(bus, [inbox], timeout=0.05)
    log.info("bus %s; plan %s: %s, %g s", description, plan.path,
             plural(len(plan.steps), "step"), plan.end)
    injector = Injector(plan, dbc, bus, inbox, target)
    try:
        if args.wait_for:
            _await_first(inbox, dbc.message(args.wait_for).frame_id, args.wait_timeout)
        injector.run()
    finally:
        notifier.stop()
        bus.shutdown()
    summary = injector.summary()
    if args.summary is not None:
        args.summary.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print(json.dumps(summary, indent=2) if args.json else _render(summary.get("steps", [])))
    return 0


def _await_first(inbox: Inbox, frame_id: int, timeout_s: float) -> None:
    """Block until a frame with `frame_id` arrives; a BusError naming it after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while (remaining := deadline - time.monotonic()) > 0:
        item = inbox.get(remaining)
        if item is not None and item[1].arbitration_id == frame_id:
            log.info("armed frame seen, plan started")
            return
    raise BusError(f"inject: no frame 0x{frame_id:03X} within {timeout_s:g} s (--wait-for)")


def _render(steps: Iterable[dict[str, Any]]) -> str:
    lines = []
    for s in steps:
        worst = min(s["rate_ratio"].values(), default=None)
        lines.append(f"  step {s['index']}: {s['action']} at {s['at']:g} s for {s['for']:g} s, "
                     f"{s['sent']} sent; slowest cyclic message at "
                     f"{'n/a' if worst is None else f'{worst:.0%}'} of its rate")
    return "\n".join(["inject: done", *lines])
