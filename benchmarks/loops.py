"""One node's real loop paced at 1 ms, for the lateness benchmark (run as its own process).

    python -m benchmarks.loops --node plant|ecu --seconds S --policies fifo,other \
        --recording REC.json --out OUT.json

The loop is the node's own (`PlantNode.run_realtime`, `EcuNode.run`), on a `ReplayBus` instead
of a network, so only the node and the clock are measured and the inputs are the real
scenario's (the in-process run's recording, encoded before the loop starts):
- plant: its own 1 ms Pacer (`TimedPacer`, which also times each tick's work); each
  PLANT_Speeds it sends is answered at once by the recorded ECU_Command of that step;
- ecu: the bus hands it the recorded PLANT_Torques + PLANT_Speeds of the next step every 1 ms
  (twice the DBC rate, to match cyclictest's interval), and times its work from that frame
  to its next read.
`fifo` asks for SCHED_FIFO at the nodes' priority and 1 ns timer slack as the nodes do,
`other` is normal scheduling (and the same timer slack). The policies run one after another
in this process, each on fresh nodes.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import json
import os
import time
from array import array
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import can

from benchmarks.procs import peak_rss_mib
from benchmarks.stats import summarise_ns
from hevhil.canio.inbox import BusReader
from hevhil.config import load_config
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import Dbc, load_dbc
from hevhil.runtime.clock import FIFO_PRIORITY, PR_SET_TIMERSLACK, Pacer
from hevhil.runtime.nodes import LoopTiming, Started, heartbeat

PERIOD_NS = 1_000_000


def set_policy(policy: str) -> str:
    """SCHED_FIFO at the nodes' priority (or normal scheduling), 1 ns timer slack."""
    granted = "other"
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    if policy == "fifo":
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
            granted = f"fifo:{FIFO_PRIORITY}"
        except (AttributeError, OSError) as exc:
            granted = f"other (SCHED_FIFO refused: {exc})"
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(1), 0, 0, 0)
    return granted


class TimedPacer(Pacer):
    """The nodes' Pacer, also timing the work between one deadline and the next wait."""

    def __init__(self, period_ns: int) -> None:
        super().__init__(period_ns)
        self.work = array("q")
        self._woke: int | None = None

    def wait(self) -> int:
        if self._woke is not None:
            self.work.append(time.monotonic_ns() - self._woke)
        k = super().wait()
        self._woke = time.monotonic_ns()
        return k


class ReplayBus(can.BusABC):
    """A bus that answers from a recording instead of a network.

    `answer(frame)` gives the frames a sent frame brings back (queued for reading); with a
    `pacer`, a read that finds nothing queued waits for its next deadline and takes
    `batch(k)`, and the time from that batch's last frame to the next read is booked as the
    reader's work. The pacer starts at the reader's first frame sent, as a plant starts on
    its ECU's first heartbeat: until then the bus is silent."""

    def __init__(self, answer: Callable[[can.Message], list[can.Message]] = lambda m: [],
                 pacer: Pacer | None = None,
                 batch: Callable[[int], list[can.Message]] | None = None) -> None:
        super().__init__(channel="replay")
        self._answer, self._pacer, self._batch = answer, pacer, batch
        self._queue: deque[can.Message] = deque()
        self.work = array("q")
        self._handed_ns: int | None = None
        self._paced = False

    def queue(self, frames: Sequence[can.Message]) -> None:
        self._queue.extend(frames)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._pacer is not None and not self._paced:
            self._pacer.start()
            self._paced = True
        self._queue.extend(self._answer(msg))

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._queue and self._pacer is not None and not self._paced:
            time.sleep(timeout or 0.0)  # silent until the reader announces itself
            return None, False
        if not self._queue and self._pacer is not None and self._batch is not None:
            if self._handed_ns is not None:
                self.work.append(time.monotonic_ns() - self._handed_ns)
            self._queue.extend(self._batch(self._pacer.wait()))
            self._handed_ns = None
        msg = self._queue.popleft() if self._queue else None
        if msg is not None and not self._queue:
            self._handed_ns = time.monotonic_ns()
        return msg, False


def _started(dbc: Dbc, bus: can.BusABC) -> Started:
    return Started(dbc, load_config(), bus, "replay", BusReader(bus))


def _replayed(recording: list[dict[str, float]], n: int) -> list[dict[str, float]]:
    """`n` steps of values from the recording, from the start again where it ends (the frames
    are encoded in step order, so Step and counter run on as on a bus)."""
    return [recording[k % len(recording)] for k in range(n)]


def plant_loop(recording: dict[str, Any], seconds: float) -> dict[str, Any]:
    """The plant node's realtime loop for `seconds`, each PLANT_Speeds answered at once."""
    from plant_node.node import PlantNode

    dbc = load_dbc()
    n_control = LoopTiming.from_dbc(dbc).control_steps(seconds)
    encoder = Encoder(dbc, "ECU_Command")
    commands = [encoder.encode(c, step=k)
                for k, c in enumerate(_replayed(recording["seen_by_plant"], n_control))]
    speeds_id, answered = dbc.message("PLANT_Speeds").frame_id, iter(commands)

    def answer(frame: can.Message) -> list[can.Message]:
        return [next(answered)] if frame.arbitration_id == speeds_id else []

    bus = ReplayBus(answer)
    bus.queue([Encoder(dbc, "ECU_Heartbeat").encode(heartbeat(dbc))])
    node = PlantNode(_started(dbc, bus), peer_timeout_s=1.0)  # it waits for that heartbeat
    pacer = TimedPacer(PERIOD_NS)
    try:
        node.run_realtime(n_control, pacer)
    finally:
        node.io.close()
    return {"lateness": summarise_ns(pacer.stats.samples, PERIOD_NS),
            "work": summarise_ns(pacer.work), "seconds": seconds}


def ecu_loop(recording: dict[str, Any], seconds: float) -> dict[str, Any]:
    """The ECU node's loop for `seconds`, a recorded control step's frames every 1 ms."""
    from ecu_node.node import EcuNode

    dbc = load_dbc()
    n_control = round(seconds * 1e9 / PERIOD_NS)  # one control step per 1 ms tick
    torques, speeds = Encoder(dbc, "PLANT_Torques"), Encoder(dbc, "PLANT_Speeds")
    steps = [[torques.encode(s), speeds.encode(s, step=k)]
             for k, s in enumerate(_replayed(recording["seen_by_ecu"], n_control))]
    pacer = Pacer(PERIOD_NS)
    bus = ReplayBus(pacer=pacer, batch=lambda k: steps[min(k, n_control - 1)])
    node = EcuNode(_started(dbc, bus), "III", realtime=True, peer_timeout_s=1.0)
    try:  # the pacer starts with the ECU's first heartbeat (ReplayBus)
        node.run(n_control)
    finally:
        node.io.close()
    return {"lateness": summarise_ns(pacer.stats.samples, PERIOD_NS),
            "work": summarise_ns(bus.work), "seconds": seconds}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.loops")
    parser.add_argument("--node", choices=("plant", "ecu"), required=True)
    parser.add_argument("--seconds", type=float, required=True)
    parser.add_argument("--policies", default="other", help="comma-separated: fifo, other")
    parser.add_argument("--recording", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    recording = json.loads(args.recording.read_text(encoding="utf-8"))
    loop = plant_loop if args.node == "plant" else ecu_loop
    results = {}
    for policy in args.policies.split(","):
        granted = set_policy(policy)
        results[policy] = {**loop(recording, args.seconds), "node": args.node,
                           "policy": granted}
    for result in results.values():
        result["peak_rss_mib"] = peak_rss_mib()
    args.out.write_text(json.dumps(results), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
