"""Fault plans: timed steps in one YAML file, and the frame manipulations they apply.

    steps:
      - {at: 1.0, for: 2.0, action: flood, id: 0x123, rate_hz: 10000}
      - {at: 0.5, for: 1.0, action: corrupt, message: ECU_Command, what: crc}

`at` and `for` are seconds of the run's time (the injector's own start for `hevhil inject`,
simulated time for a node's in-line hook). Where a step can run is honest about a bus:

    action   hevhil inject (a third node on the bus)      in-line hook (the receiving node)
    drop     refused: nobody can remove a frame from a bus  frame not seen (share or window)
    delay    a late copy of each frame (a replay)           frame seen delay_ms later
    corrupt  an extra copy with a bad crc/counter/bit/ID    the frame itself is changed
    freeze   forged next frames (front-running the counter) signal held in the frame
    flood    frames of `id` at rate_hz                      refused
    junk     non-CAN datagrams (udp_multicast only)         refused

Errors are one-line ConfigErrors naming the file and the step, before anything runs.
`StepActions.apply` is the one dispatcher of the per-frame actions for both sides; only
what is done with its `Effect` differs (the injector sends extra frames, the hook hands the
node what it sees).
"""

from __future__ import annotations

import copy
import random
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from hevhil.config import Choice, Integer, Number, read_yaml, validate
from hevhil.errors import ConfigError
from hevhil.protocol.codec import profile2_crc, signal_values
from hevhil.protocol.dbc import COUNTER, PROTOCOL_SIGNALS, STEP, Dbc

ACTIONS = ("drop", "delay", "corrupt", "freeze", "flood", "junk")
BUS_ACTIONS = frozenset({"delay", "corrupt", "freeze", "flood", "junk"})
INLINE_ACTIONS = frozenset({"drop", "delay", "corrupt", "freeze"})
CORRUPTIONS = ("crc", "counter", "bit", "data_id")
COUNTER_JUMP = 5  # a corrupt counter: a WRONGSEQUENCE jump, with a correct CRC
DATA_ID_FLIP = 0x5A
_TEXT = object()  # marker: a string checked against the DBC, not a schema leaf
_COMMON = {"at": Number("s", 0, 3600), "for": Number("s", 0.001, 3600),
           "action": Choice(*ACTIONS)}
_EXTRA: dict[str, dict[str, Any]] = {
    "drop": {"message": _TEXT, "share": Number("", 0, 1), "seed": Integer(0, 2**32 - 1)},
    "delay": {"message": _TEXT, "delay_ms": Number("ms", 0, 10_000)},
    "corrupt": {"message": _TEXT, "what": Choice(*CORRUPTIONS), "bit": Integer(0, 63)},
    "freeze": {"message": _TEXT, "signal": _TEXT},
    "flood": {"id": Integer(0, 0x7FF), "rate_hz": Number("Hz", 1, 50_000),
              "dlc": Integer(0, 8)},
    "junk": {"rate_hz": Number("Hz", 1, 50_000), "size": Integer(1, 1400)},
}
_DEFAULTS = {"share": 1.0, "seed": 0, "bit": 0, "dlc": 8, "size": 16}


@dataclass(frozen=True)
class Step:
    """One timed fault; `args` holds the action's own keys."""

    index: int
    at: float
    duration: float
    action: str
    args: dict[str, Any]

    def active(self, t_s: float) -> bool:
        return self.at <= t_s < self.at + self.duration

    @property
    def end(self) -> float:
        return self.at + self.duration


@dataclass(frozen=True)
class Plan:
    path: Path
    steps: tuple[Step, ...]

    @property
    def end(self) -> float:
        return max((s.end for s in self.steps), default=0.0)


def load_plan(path: Path | str, dbc: Dbc, where: str) -> Plan:
    """Read and check the plan at `path` for `where` ('bus' or 'inline')."""
    path = Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict) or set(data) != {"steps"} or not isinstance(
            data["steps"], list) or not data["steps"]:
        raise ConfigError(f"{path}: expected a mapping with one key 'steps': a list of steps")
    return Plan(path, tuple(_step(path, i, raw, dbc, where)
                            for i, raw in enumerate(data["steps"])))


def _step(path: Path, i: int, raw: Any, dbc: Dbc, where: str) -> Step:
    prefix = f"steps[{i}]."
    if not isinstance(raw, dict) or raw.get("action") not in ACTIONS:
        got = raw.get("action") if isinstance(raw, dict) else raw
        raise ConfigError(f"{path}: {prefix}action: expected one of {', '.join(ACTIONS)}, "
                          f"got {got!r}")
    action = raw["action"]
    allowed = BUS_ACTIONS if where == "bus" else INLINE_ACTIONS
    if action not in allowed:
        why = ("a third node cannot remove frames from a bus: use the in-line hook "
               "(--faults on the nodes, or faults.yaml in the config folder)") if where == "bus" \
            else "only a node on the bus can send: use `hevhil inject --plan`"
        raise ConfigError(f"{path}: {prefix}action: {action} is not possible here: {why}")
    extra = _EXTRA[action]
    schema = {**_COMMON, **{k: v for k, v in extra.items() if v is not _TEXT}}
    values = {k: v for k, v in raw.items() if extra.get(k) is not _TEXT}
    for key in extra:
        if key in _DEFAULTS:
            values.setdefault(key, _DEFAULTS[key])
    checked = validate(values, schema, str(path), prefix)
    for key in (k for k, v in extra.items() if v is _TEXT):
        checked[key] = _text(path, prefix, key, raw, dbc)
    args = {k: v for k, v in checked.items() if k not in _COMMON}
    return Step(i, checked["at"], checked["for"], action, args)


def _text(path: Path, prefix: str, key: str, raw: dict[str, Any], dbc: Dbc) -> str:
    value = raw.get(key)
    if key == "message":
        names = [m.name for m in dbc.db.messages]
        if value not in names:
            raise ConfigError(f"{path}: {prefix}message: expected one of {', '.join(names)}, "
                              f"got {value!r}")
        return str(value)
    signals = [s.name for s in dbc.message(raw["message"]).signals
               if s.name not in PROTOCOL_SIGNALS]
    if value not in signals:
        raise ConfigError(f"{path}: {prefix}signal: expected one of {', '.join(signals)}, "
                          f"got {value!r}")
    return str(value)


# -- frame manipulations (pure) ---------------------------------------------------------------
def with_data(msg: can.Message, data: bytes) -> can.Message:
    """A copy of `msg` (ID, flags, timestamp) carrying `data`."""
    frame = copy.copy(msg)
    frame.data, frame.dlc = bytearray(data), len(data)
    return frame


def _with_crc(data: bytearray, data_id: int) -> bytes:
    data[0] = profile2_crc(data, data_id)
    return bytes(data)


def corrupt(msg: can.Message, what: str, dbc: Dbc, bit: int = 0) -> can.Message:
    """A copy of `msg` with one fault: crc (byte 0 inverted), counter (+5, CRC correct), a
    flipped payload bit (CRC left as it was), or a CRC computed with another data ID."""
    message = dbc.db.get_message_by_frame_id(msg.arbitration_id)
    data_id = dbc.data_id[message.name]
    data = bytearray(msg.data)
    if what == "crc":
        data[0] ^= 0xFF
    elif what == "bit":
        data[bit // 8 % len(data)] ^= 1 << (bit % 8)
    elif what == "counter":
        raw = signal_values(message, bytes(data), scaling=False)
        raw[COUNTER] = (int(raw[COUNTER]) + COUNTER_JUMP) % dbc.counter_modulo
        data = bytearray(_with_crc(bytearray(message.encode(raw, scaling=False)), data_id))
    else:
        data = bytearray(_with_crc(data, data_id ^ DATA_ID_FLIP))
    return with_data(msg, bytes(data))


def forge(msg: can.Message, dbc: Dbc, signal: str, value: float, advance: bool) -> can.Message:
    """`msg` with `signal` set to `value` (physical), CRC recomputed. With `advance`, the
    counter (and Step) are those of the sender's next frame: the masquerade E2E cannot see."""
    message = dbc.db.get_message_by_frame_id(msg.arbitration_id)
    values = signal_values(message, bytes(msg.data))
    values[signal] = value
    if advance:
        values[COUNTER] = (int(values[COUNTER]) + 1) % dbc.counter_modulo
        if STEP in values:
            values[STEP] = (int(values[STEP]) + 1) % dbc.step_modulo
    data = bytearray(message.encode(values, strict=False))
    return with_data(msg, _with_crc(data, dbc.data_id[message.name]))


@dataclass(frozen=True)
class Effect:
    """What one step does to one frame.

    `frame`: in-line, the frame as the node sees it now (None: taken away); on the bus, an
    extra frame to send now (None: nothing). `late`: a frame due `delay_ms` later."""

    frame: can.Message | None
    count: str
    late: can.Message | None = None
    delay_ms: float = 0.0


class StepActions:
    """The per-frame actions of a plan (drop, delay, corrupt, freeze) for one side.

    `on_bus`: a third node's copies (a freeze forges the sender's next frame, which front-runs
    its counter); otherwise the receiving node's own view (the frame itself is changed)."""

    def __init__(self, plan: Plan, dbc: Dbc, on_bus: bool) -> None:
        self.dbc, self.on_bus = dbc, on_bus
        self._rng = {s.index: random.Random(s.args.get("seed", 0)) for s in plan.steps}
        self._frozen: dict[int, float] = {}  # step index -> the value it holds

    def apply(self, step: Step, frame: can.Message) -> Effect:
        action, args = step.action, step.args
        if action == "drop":  # in-line only: load_plan refuses it for a bus
            if args["share"] < 1.0 and self._rng[step.index].random() >= args["share"]:
                return Effect(frame, "")
            return Effect(None, "dropped")
        if action == "delay":  # in-line the frame comes later; on a bus a late copy follows it
            late = copy.copy(frame) if self.on_bus else frame
            return Effect(None, "delayed", late, args["delay_ms"])
        if action == "corrupt":
            return Effect(corrupt(frame, args["what"], self.dbc, args["bit"]), "corrupted")
        message = self.dbc.db.get_message_by_frame_id(frame.arbitration_id)
        value = self._frozen.setdefault(
            step.index, float(signal_values(message, bytes(frame.data))[args["signal"]]))
        return Effect(forge(frame, self.dbc, args["signal"], value, advance=self.on_bus),
                      "frozen")


# -- the in-line hook a node applies to what it receives ---------------------------------------
class FaultHook:
    """The in-line steps of a plan for the frames one node receives, on its own time.

    `receive(msg, t_s)` returns the frames the node should decode now: none (dropped, or held
    back), the frame (changed or not), and any held-back frames that are due. `phase` maps
    the run's time to the plan's (a long run's time in its lap: the plan is replayed every
    lap); held-back frames fall due on the run's own time. `by_message` counts what was done
    to each message's frames (a soak explains each lost frame by it).
    """

    def __init__(self, plan: Plan, dbc: Dbc, node: str,
                 phase: Callable[[float], float] | None = None) -> None:
        received = {m.frame_id for m in dbc.received_by(node)}
        self._steps = [(s, dbc.message(s.args["message"]).frame_id) for s in plan.steps
                       if dbc.message(s.args["message"]).frame_id in received]
        self._actions = StepActions(plan, dbc, on_bus=False)
        self._phase = phase or (lambda t: t)
        self._late: list[tuple[int, can.Message]] = []  # (due in whole us, frame)
        self.counts: dict[str, int] = {}
        self.by_message: dict[str, dict[str, int]] = {}

    def __bool__(self) -> bool:
        return bool(self._steps)

    def receive(self, msg: can.Message, t_s: float) -> list[can.Message]:
        out = self.due(t_s)
        frame: can.Message | None = msg
        plan_t = self._phase(t_s)
        for step, frame_id in self._steps:
            if frame is None or frame.arbitration_id != frame_id or not step.active(plan_t):
                continue
            effect = self._actions.apply(step, frame)
            if effect.count:
                self.counts[effect.count] = self.counts.get(effect.count, 0) + 1
                done = self.by_message.setdefault(step.args["message"], {})
                done[effect.count] = done.get(effect.count, 0) + 1
            if effect.late is not None:
                self._late.append((_us(t_s) + round(effect.delay_ms * 1000), effect.late))
            frame = effect.frame
        if frame is not None:
            out.append(frame)
        return out

    def due(self, t_s: float) -> list[can.Message]:
        """Held-back frames whose time has come, oldest first."""
        now_us = _us(t_s)
        ready = [m for due, m in self._late if due <= now_us]
        self._late = [(due, m) for due, m in self._late if due > now_us]
        return ready


def _us(t_s: float) -> int:
    """Seconds as whole microseconds, so 0.010 + 0.003 s is due at 0.013 s."""
    return round(t_s * 1_000_000)
