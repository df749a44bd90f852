"""A run's trace rebuilt from its recorded CAN frames, decoded with the DBC.

Each PLANT_Speeds frame is one row of the control grid (the DBC's control period): its Step
(modulo the DBC's Step range) is unwrapped into the control step k, so t = k * period from
the start of the run (a log from `hevhil run`,
a node's or a monitor's `--log` started with the run begins at step 0). The row takes

- EngineSpeed, MotorSpeed, VehicleSpeed, ClutchState from that PLANT_Speeds;
- ClutchTorque, LoadTorque, VehicleAccel from the PLANT_Torques sent just before it;
- LiningTemp from the latest PLANT_Status (100 ms);
- the ECU_Command that answered step k-1: the command in force while the plant advanced to
  t_k, which is what `hevhil.harness.simulate`'s trace stores beside the state it produced;
- v_target from the scenario's drive cycle at t.

Every frame is judged by the nodes' own frame pipeline (`codec.Decoder`: DLC, E2E CRC, range,
value table, alive counter), on the log's timestamps; the frames it rejects are skipped and
counted by reason. Rows missing because frames were lost are filled by linear interpolation
(states: the previous value) so the metrics see the uniform grid they assume; how many were
filled is reported. The case comes from ECU_Status.Case, through the DBC's Case value table.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import can
import numpy as np

from hevhil.protocol.codec import Decoder
from hevhil.protocol.dbc import CASE_SIGNAL, STEP, Dbc
from hevhil.runtime.drive_cycle import DriveCycle
from hevhil.runtime.trace import COLUMNS, COMMANDS, KMH

_STATE_COLUMNS = ("clutch_state", "DriveMode")
REJECTED = ("dlc", "crc", "range", "value_table", "repeated", "wrong_sequence")


@dataclass
class LogTrace:
    """The rebuilt trace and what was found on the way."""

    trace: dict[str, np.ndarray]
    case: str | None
    frames: int
    rows_filled: int
    skipped: Counter[str] = field(default_factory=Counter)


class _Rows:
    """Accumulates one row per PLANT_Speeds and the commands by the step they answer."""

    def __init__(self, dbc: Dbc) -> None:
        self.rows: dict[int, dict[str, float]] = {}
        self.commands: dict[int, dict[str, float]] = {}
        self.torques: dict[str, float] = {}
        self.lining_temp = 0.0
        self.case: str | None = None
        self._step_modulo = dbc.step_modulo
        self._cases = {dbc.case_code(case): case for case in dbc.cases}
        self._k: int | None = None
        self._k_of_step: dict[int, int] = {}

    def speeds(self, values: dict[str, float]) -> None:
        step = int(values[STEP])
        if self._k is None:
            k = step  # the log starts with the run (within its first Step range)
        else:
            delta = (step - self._k) % self._step_modulo
            if delta == 0:
                return  # a repeated frame carries no new row
            k = self._k + delta
        self._k = k
        self._k_of_step[step] = k
        measurements = {**values, **self.torques, "LiningTemp": self.lining_temp}
        self.rows[k] = {name: float(measurements.get(signal, np.nan)) * factor
                        for name, (signal, factor) in COLUMNS.items()}

    def command(self, values: dict[str, float]) -> None:
        k = self._k_of_step.get(int(values[STEP]))
        if k is not None:
            self.commands[k] = {name: float(values[name]) for name in COMMANDS}

    def case_of(self, code: float) -> str | None:
        return self._cases.get(int(code), self.case)


def decode_frames(frames: Iterable[can.Message], decoder: Decoder,
                  names: dict[int, str]) -> Iterator[tuple[str, dict[str, float]]]:
    """(message name, raw-choice physical values) of each frame the pipeline accepts."""
    for msg in frames:
        values = decoder.decode(msg, round(msg.timestamp * 1e9))
        if values is not None:
            yield names[msg.arbitration_id], values


def trace_from_decoded(decoded: Iterable[tuple[str, dict[str, float]]],
                       drive_cycle: Sequence[Sequence[float]], dbc: Dbc) -> LogTrace:
    """Trace columns on the control grid from decoded messages in bus order."""
    rows, count = _Rows(dbc), 0
    for name, values in decoded:
        count += 1
        _dispatch(rows, name, values)
    if not rows.rows:
        return LogTrace({}, rows.case, count, 0)
    trace, filled = _grid(rows, DriveCycle(drive_cycle), dbc.control_period_ns / 1e9)
    return LogTrace(trace, rows.case, count, filled)


def trace_from_frames(frames: Iterable[can.Message], dbc: Dbc,
                      drive_cycle: Sequence[Sequence[float]]) -> LogTrace:
    """Judge and decode `frames` (file order) into trace columns on the control grid."""
    decoder = Decoder(dbc)
    names = {m.frame_id: m.name for m in dbc.db.messages}
    counted = _Counting(frames)
    result = trace_from_decoded(decode_frames(counted, decoder, names), drive_cycle, dbc)
    result.frames = counted.count
    result.skipped = Counter({k: v for k, v in decoder.ignored.items() if v})
    for state in decoder.states.values():
        for kind in REJECTED:
            if state.counts[kind]:
                result.skipped[kind] += state.counts[kind]
    return result


class _Counting:
    """An iterable of frames that counts what went through it."""

    def __init__(self, frames: Iterable[can.Message]) -> None:
        self._frames, self.count = frames, 0

    def __iter__(self) -> Iterator[can.Message]:
        for msg in self._frames:
            self.count += 1
            yield msg


def _dispatch(rows: _Rows, name: str, values: dict[str, float]) -> None:
    if name == "PLANT_Speeds":
        rows.speeds(values)
    elif name == "PLANT_Torques":
        rows.torques = dict(values)
    elif name == "ECU_Command":
        rows.command(values)
    elif name == "PLANT_Status":
        rows.lining_temp = float(values["LiningTemp"])
    elif name == "ECU_Status":
        rows.case = rows.case_of(values[CASE_SIGNAL])


def _grid(rows: _Rows, cycle: DriveCycle,
          period_s: float) -> tuple[dict[str, np.ndarray], int]:
    ks = np.array(sorted(rows.rows))
    grid = np.arange(ks[0], ks[-1] + 1)
    t = grid * period_s
    trace: dict[str, np.ndarray] = {"t": t}
    trace["v_target"] = cycle.speeds_kmh(t) * KMH
    zero = dict.fromkeys(COMMANDS, 0.0)
    columns = {name: [rows.rows[k][name] for k in ks] for name in COLUMNS}
    columns.update({name: [rows.commands.get(k - 1, zero)[name] for k in ks] for name in COMMANDS})
    for name, values in columns.items():
        trace[name] = _fill(grid, ks, np.asarray(values, dtype=float), name in _STATE_COLUMNS)
    return trace, int(grid.size - ks.size)


def _fill(grid: np.ndarray, ks: np.ndarray, values: np.ndarray, hold: bool) -> np.ndarray:
    if grid.size == ks.size:
        return values
    if hold:
        return values[np.searchsorted(ks, grid, side="right") - 1]
    return np.interp(grid, ks, values)
