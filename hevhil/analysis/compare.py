"""One node's answers in a recording against its answers in a replay, signal by signal.

`answers(frames, dbc, node)` takes the frames of `node` (its DBC sender) out of a log, from its
first control-step frame on: what it sent before (a lockstep ECU's heartbeats while it waits
for the plant, as many as the wall clock allowed) answers nothing. The n-th frame of a message
belongs to control step n x its cycle in control steps (the DBC's cycle times: a lockstep node
sends its cyclic frames on step time, so that is exact there).

`compare(recorded, replayed, dbc)` lines the two up frame by frame per message and compares
every application signal (all but CRC, AliveCounter and Step, which the protocol fills in) in
the DBC's raw counts: max and RMS difference (physical units), and the first step where they
part by more than the tolerance, `tolerance_steps` DBC steps of that signal (its scale: one
count by default, so a deterministic replay must match to the bit and any real change shows).
A replay that sent fewer frames than the recording parts at its first missing one.

Two signals are reported but not judged, TIMING_SIGNALS: the loops' overrun counters and
lateness measure the host's timing (a lockstep ECU books an answer later than its control
period as an overrun), which a replay does not reproduce. Their names are checked against the
DBC when the comparison starts.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from hevhil.console import plural
from hevhil.errors import DbcError
from hevhil.protocol.dbc import CONTROL_MESSAGES, Dbc

TIMING_SIGNALS = ("Overruns", "LatenessMax")


@dataclass(frozen=True)
class SignalDiff:
    """One signal, recorded against replayed, over the frames both have."""

    message: str
    signal: str
    unit: str
    scale: float
    tolerance: float  # physical: tolerance_steps x |scale|
    judged: bool
    steps: np.ndarray = field(repr=False)  # the control step of each compared frame
    recorded: np.ndarray = field(repr=False)  # physical values
    replayed: np.ndarray = field(repr=False)
    first_step: int | None  # where |difference| first exceeds the tolerance

    @property
    def name(self) -> str:
        return f"{self.message}.{self.signal}"

    @property
    def max_diff(self) -> float:
        diff = np.abs(self.replayed - self.recorded)
        return float(diff.max()) if diff.size else 0.0

    @property
    def rms_diff(self) -> float:
        diff = self.replayed - self.recorded
        return float(np.sqrt(np.mean(diff * diff))) if diff.size else 0.0

    @property
    def passed(self) -> bool:
        return self.first_step is None

    def as_dict(self) -> dict[str, Any]:
        return {"message": self.message, "signal": self.signal, "unit": self.unit,
                "max_diff": self.max_diff, "rms_diff": self.rms_diff,
                "tolerance": self.tolerance, "first_step": self.first_step,
                "compared": int(self.steps.size), "judged": self.judged,
                "passed": self.passed}


@dataclass(frozen=True)
class Comparison:
    """Every signal of one node, and the frames each side has per message."""

    node: str
    period_s: float
    tolerance_steps: float
    signals: tuple[SignalDiff, ...]
    frames: dict[str, tuple[int, int]]  # message: (recorded, replayed)
    missing_from: dict[str, int]  # message: the step of its first frame the replay lacks

    @property
    def differing(self) -> tuple[SignalDiff, ...]:
        return tuple(s for s in self.signals if s.judged and not s.passed)

    @property
    def first_step(self) -> int | None:
        """The first step where the replay parts from the recording (None: it does not)."""
        steps = [s.first_step for s in self.differing if s.first_step is not None]
        steps += list(self.missing_from.values())
        return min(steps) if steps else None

    @property
    def passed(self) -> bool:
        return self.first_step is None

    def as_dict(self) -> dict[str, Any]:
        first = self.first_step
        return {"node": self.node, "passed": self.passed, "first_step": first,
                "first_time_s": None if first is None else first * self.period_s,
                "tolerance_steps": self.tolerance_steps,
                "frames": {name: {"recorded": rec, "replayed": rep}
                           for name, (rec, rep) in self.frames.items()},
                "missing_from_step": dict(self.missing_from),
                "signals": [s.as_dict() for s in self.signals]}


def answers(frames: Iterable[can.Message], dbc: Dbc, node: str) -> dict[str, list[bytes]]:
    """The payloads `node` sent, per message, from its first control-step frame on."""
    names = {m.frame_id: m.name for m in dbc.sent_by(node)}
    found: dict[str, list[bytes]] = {name: [] for name in names.values()}
    started = False
    for msg in frames:
        name = names.get(msg.arbitration_id)
        if name is None or msg.is_error_frame or msg.is_remote_frame:
            continue
        started = started or name in CONTROL_MESSAGES
        if started:
            found[name].append(bytes(msg.data))
    return found


def check_timing_signals(dbc: Dbc) -> None:
    """DbcError if a name in TIMING_SIGNALS is no signal of the DBC (renamed: say so)."""
    present = {s for m in dbc.db.messages for s in dbc.app_signals(m.name)}
    for name in TIMING_SIGNALS:
        if name not in present:
            raise DbcError(f'{dbc.path}: no signal "{name}", which a replay reports without '
                           "judging it (a loop's timing): hevhil.analysis.compare.TIMING_SIGNALS")


def compare(recorded: Mapping[str, Sequence[bytes]], replayed: Mapping[str, Sequence[bytes]],
            dbc: Dbc, node: str, tolerance_steps: float = 1.0) -> Comparison:
    """Every application signal of `node`'s messages, recorded against replayed."""
    check_timing_signals(dbc)
    signals, frames, missing = [], {}, {}
    for message in dbc.sent_by(node):
        name = message.name
        rec, rep = list(recorded.get(name, ())), list(replayed.get(name, ()))
        frames[name] = (len(rec), len(rep))
        every = dbc.control_steps(name)
        if len(rep) < len(rec):
            missing[name] = len(rep) * every
        both = min(len(rec), len(rep))
        steps = np.arange(both) * every
        layout = dbc.layout(name)
        for signal in dbc.app_signals(name):
            laid = layout.signal(signal)
            raw_rec = np.array([laid.raw(data) for data in rec[:both]], dtype=float)
            raw_rep = np.array([laid.raw(data) for data in rep[:both]], dtype=float)
            beyond = np.flatnonzero(np.abs(raw_rep - raw_rec) > tolerance_steps + 1e-9)
            judged = signal not in TIMING_SIGNALS
            unit = next(s.unit for s in message.signals if s.name == signal) or ""
            signals.append(SignalDiff(
                name, signal, unit, laid.scale, tolerance_steps * abs(laid.scale), judged,
                steps, raw_rec * laid.scale + laid.offset, raw_rep * laid.scale + laid.offset,
                int(steps[beyond[0]]) if judged and beyond.size else None))
    return Comparison(node, dbc.control_period_ns / 1e9, tolerance_steps, tuple(signals),
                      frames, missing)


def _number(value: float) -> str:
    return "0" if value == 0 else f"{value:.4g}"


def render(comparison: Comparison) -> str:
    """The table of every signal and the verdict, as text."""
    steps = "step" if comparison.tolerance_steps == 1 else "steps"
    rule = f"{comparison.tolerance_steps:g} DBC {steps}"
    lines = [f"  {'signal':<32} {'unit':<6} {'max diff':>10} {'rms diff':>10} "
             f"{'tolerance':>10}  first step"]
    for s in comparison.signals:
        if not s.judged:
            verdict = "(a loop's timing: not judged)"
        elif s.first_step is None:
            verdict = "-"
        else:
            verdict = f"{s.first_step} (t = {s.first_step * comparison.period_s:.3f} s)"
        lines.append(f"  {s.name:<32} {s.unit or '-':<6} {_number(s.max_diff):>10} "
                     f"{_number(s.rms_diff):>10} {_number(s.tolerance):>10}  {verdict}")
    for name, step in comparison.missing_from.items():
        rec, rep = comparison.frames[name]
        lines.append(f"  {name}: the replay has {rep} of the recording's {plural(rec, 'frame')} "
                     f"(none from step {step})")
    first = comparison.first_step
    if first is None:
        judged = sum(s.judged for s in comparison.signals)
        lines.append(f"PASS: all {judged} judged signals within {rule}")
    else:
        names = [s.name for s in comparison.differing if s.first_step == first]
        names += [f"{n} (missing)" for n, step in comparison.missing_from.items() if step == first]
        count = len(comparison.differing)
        lines.append(f"FAIL: {count} signal{'s' if count != 1 else ''} beyond {rule}; the replay "
                     f"parts from the recording at step {first} "
                     f"(t = {first * comparison.period_s:.3f} s): {', '.join(names)}")
    return "\n".join(lines)
