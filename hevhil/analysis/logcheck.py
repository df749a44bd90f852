"""A log read end to end and checked frame by frame: what a long run left, and whether its
counters held.

`check_log(path, dbc)` streams the log (`hevhil.canio.recording.read_log`: a record that
cannot be read stops it, saying where and how much was read) through the nodes' own frame
pipeline (`codec.Decoder` without a node: DLC, E2E CRC, range, value table, the 4-bit alive
counter) and counts per message its frames and the receiver's verdicts. It follows the 8-bit
Step of PLANT_Speeds across the whole log (each frame must be the next control step: a gap
or a repeat is counted) and the Step of ECU_Command (each answers a PLANT_Speeds: a gap is a
step the ECU did not answer). Nothing is kept per frame, so an hour's log (5 million frames)
is read in flat memory.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hevhil.canio.recording import read_log
from hevhil.protocol.codec import Decoder
from hevhil.protocol.dbc import STEP, Dbc

VERDICTS = ("initial", "ok", "lost", "frames_lost", "repeated", "wrong_sequence", "crc", "dlc",
            "range", "value_table")


@dataclass
class StepRun:
    """A Step followed frame by frame: steps counted, and how it went off the +1 line."""

    modulo: int
    steps: int = 0  # frames that advanced it (the first included)
    gaps: int = 0  # times it jumped ahead
    missing: int = 0  # steps skipped in those jumps
    repeats: int = 0
    _last: int | None = None

    def see(self, step: int) -> None:
        if self._last is not None:
            delta = (step - self._last) % self.modulo
            if delta == 0:
                self.repeats += 1
                return
            if delta > 1:
                self.gaps += 1
                self.missing += delta - 1
        self.steps += 1
        self._last = step

    def summary(self) -> dict[str, int]:
        return {"steps": self.steps, "gaps": self.gaps, "missing": self.missing,
                "repeats": self.repeats}


@dataclass
class LogCheck:
    path: Path
    frames: int = 0
    by_message: dict[str, Counter[str]] = field(default_factory=dict)
    ignored: Counter[str] = field(default_factory=Counter)
    speeds: StepRun | None = None
    commands: StepRun | None = None
    first_s: float | None = None
    last_s: float | None = None

    def summary(self) -> dict[str, Any]:
        return {"log": str(self.path), "frames": self.frames,
                "span_s": None if self.first_s is None or self.last_s is None
                else round(self.last_s - self.first_s, 3),
                "by_message": {name: dict(c) for name, c in sorted(self.by_message.items())},
                "ignored": dict(self.ignored),
                "PLANT_Speeds_step": self.speeds.summary() if self.speeds else None,
                "ECU_Command_step": self.commands.summary() if self.commands else None}


def check_log(path: Path | str, dbc: Dbc) -> LogCheck:
    """Read the log at `path` end to end and check every frame (see the module docstring)."""
    decoder = Decoder(dbc)
    names = {m.frame_id: m.name for m in dbc.db.messages}
    result = LogCheck(Path(path), speeds=StepRun(dbc.step_modulo),
                      commands=StepRun(dbc.step_modulo))
    assert result.speeds is not None and result.commands is not None
    runs = {"PLANT_Speeds": result.speeds, "ECU_Command": result.commands}
    for msg in read_log(path):
        result.frames += 1
        if result.first_s is None:
            result.first_s = msg.timestamp
        result.last_s = msg.timestamp
        values = decoder.decode(msg, round(msg.timestamp * 1e9))
        name = names.get(msg.arbitration_id)
        if values is not None and name in runs:
            runs[name].see(int(values[STEP]))
    for name, state in decoder.states.items():
        counts = Counter({kind: state.counts[kind] for kind in VERDICTS if state.counts[kind]})
        counts["frames"] = state.received
        result.by_message[name] = counts
    result.ignored = Counter({k: n for k, n in decoder.ignored.items() if n})
    return result
