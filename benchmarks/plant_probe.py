"""The plant node with a stopwatch: sensor-to-actuator latency and the frames' exact bits.

    python -m benchmarks.plant_probe <plant_node's flags> --probe-out FILE

It is `plant_node.node.PlantNode` run exactly as `python -m plant_node` runs it, with two
hooks: the time each PLANT_Speeds frame (step j) left through `bus.send`, and, for the
ECU_Command answering step j, (a) when it arrived at the plant's socket (the Inbox's stamp
on the Notifier thread) and (b) when the plant's 1 ms loop picked it up. It also counts
every frame it sent and received with its exact stuffed length (benchmarks.busload_bench), for
the measured bus load. Only realtime runs are probed (lockstep has no wall-clock meaning).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import can

from benchmarks.busload_bench import frame_bits
from benchmarks.procs import peak_rss_mib
from benchmarks.stats import summarise_ns
from hevhil.protocol.dbc import STEP
from hevhil.protocol.layout import MessageLayout
from hevhil.runtime.node_cli import main_guard, node_parser
from hevhil.runtime.nodes import duration_s, start, write_summary
from plant_node.node import NODE, PlantNode


class CountingBus:
    """The node's bus, counting each frame sent and its bits, and stamping PLANT_Speeds."""

    def __init__(self, bus: can.BusABC, speeds: MessageLayout, sent_at: dict[int, int]) -> None:
        self._bus, self._speeds, self._sent_at = bus, speeds, sent_at
        self._step = speeds.signal(STEP)
        self.frames, self.bits = 0, 0

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._bus.send(msg, timeout)
        if msg.arbitration_id == self._speeds.frame_id:
            self._sent_at[self._step.raw(bytes(msg.data))] = time.monotonic_ns()
        self.frames += 1
        self.bits += frame_bits(msg.arbitration_id, bytes(msg.data))

    def __getattr__(self, name: str):
        return getattr(self._bus, name)


class ProbedPlant(PlantNode):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.sent_at: dict[int, int] = {}
        dbc = self.io.dbc
        self.bus = CountingBus(self.io.bus, dbc.layout("PLANT_Speeds"), self.sent_at)
        self.io.bus = self.bus  # type: ignore[assignment] # a proxy with the bus's interface
        self.arrived_ns: list[int] = []
        self.used_ns: list[int] = []
        self.rx_frames, self.rx_bits = 0, 0
        self.rx_kinds: Counter = Counter()
        self.first_step_ns: int | None = None  # when step 0 started

    def _receive_pending(self, now_ns: int) -> None:
        if self.first_step_ns is None:
            self.first_step_ns = now_ns
        for arrived, msg in self.io.inbox.drain():
            values = self.rx.decode(msg, now_ns)
            self.rx_frames += 1
            self.rx_bits += frame_bits(msg.arbitration_id, bytes(msg.data))
            if values is None or msg.arbitration_id != self.command_id:
                continue
            sent = self.sent_at.pop(int(values[STEP]), None)
            if sent is not None:
                self.arrived_ns.append(arrived - sent)
                self.used_ns.append(now_ns - sent)

    def samples(self) -> dict:
        """Each step's lateness and the loop's origin: step i was due at t0 + i ms."""
        lateness = list(self.timing.samples) if hasattr(self, "timing") else []
        t0 = None if self.first_step_ns is None or not lateness else \
            self.first_step_ns - lateness[0]
        return {"t0_ns": t0, "period_ns": self.loop.plant_ns, "lateness_ns": lateness}

    def probe(self) -> dict:
        wall = self.wall_s or math.nan
        return {"answer_arrived": summarise_ns(self.arrived_ns),
                "answer_used_by_loop": summarise_ns(self.used_ns),
                "answered": len(self.arrived_ns),
                "speeds_sent": self.tx.sent.get("PLANT_Speeds", 0),
                "wall_s": self.wall_s,
                "frames_per_s": (self.bus.frames + self.rx_frames) / wall,
                "bits_per_s": (self.bus.bits + self.rx_bits) / wall,
                "plant_frames_per_s": self.bus.frames / wall,
                "ecu_frames_per_s": self.rx_frames / wall,
                "plant_lateness": summarise_ns(self.timing.samples, self.loop.plant_ns),
                "peak_rss_mib": peak_rss_mib()}


def main(argv: Sequence[str] | None = None) -> int:
    parser = node_parser("benchmarks.plant_probe", "plant_node with a stopwatch")
    parser.add_argument("--probe-out", type=Path, required=True)
    parser.add_argument("--samples-out", type=Path,
                        help="also write each step's lateness and the loop's start (monotonic "
                             "ns), to split the run by what else ran when")

    def body(args: argparse.Namespace) -> int:
        started = start(args, NODE)
        node = ProbedPlant(started, args.peer_timeout)
        n_control = started.timing.control_steps(duration_s(args, started.config))
        try:
            node.run_realtime(n_control)
        finally:
            started.close()
            write_summary(args.summary, node.summary(args.clock, args.case))
            if args.samples_out is not None:  # also when stopped by SIGTERM
                args.samples_out.write_text(json.dumps(node.samples()), encoding="utf-8")
        args.probe_out.write_text(json.dumps(node.probe()), encoding="utf-8")
        return 0

    return main_guard("plant", body, parser, argv)


if __name__ == "__main__":
    sys.exit(main())
