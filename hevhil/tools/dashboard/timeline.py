"""The plotted rows: the run's own (simulated) time from the bus, decimated for the screen.

Time axis: PLANT_Speeds carries the 8-bit Step of each 2 ms control step. The ECU's own
`StepClock` unwraps it (and, for a dashboard that joins a run under way, takes the absolute
step from the PLANT_Heartbeat phase), so the x axis is the run's time in realtime and lockstep
runs alike, and a derivative is taken over simulated seconds, not over however fast a lockstep
run happens to play.

One row per ROW_STEPS control steps (10 ms of simulated time: 3,000 rows for a 30 s window),
taken at the first PLANT_Speeds frame of each 10 ms with the latest value of every column.
Jerk is worked out on every control step and the row keeps the largest |jerk| of its 10 ms,
sign included, so a spike shorter than a row is not decimated away.

Jerk: VehicleAccel (0.02 m/s^2 per bit) differentiated over one 2 ms step would be quantisation
noise of 10 m/s^3 per bit, the comfort limit itself. It goes through the 10 Hz Butterworth of
`hevhil.runtime.metrics` first, run forward only (live data has no future), so it lags a few ms
behind the zero-phase figure `hevhil report` gives.

Target speed: it is not on the bus. With a scenario's drive cycle (the same scenario.yaml the
nodes read; `--config`), the target is that cycle at the Step-counted time: labelled as such
on the page, and absent (None) while the time is not known.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

from ecu_node.safety import StepClock, StepPhase
from hevhil.protocol.dbc import Dbc
from hevhil.runtime.drive_cycle import target_speed_kmh
from hevhil.runtime.metrics import JERK_CUTOFF_HZ, butterworth2

ROW_STEPS = 5  # control steps per row (10 ms with the shipped DBC's 2 ms)
HISTORY_S = 30.0
PACE_WINDOW_NS = 1_000_000_000
RESTART_S = 1.0  # a count that jumps by more than this (or goes back) is a new time base

# column -> (message, signal) it is read from; t, TargetSpeed and Jerk are worked out here.
SOURCES: dict[str, tuple[str, str]] = {
    "EngineSpeed": ("PLANT_Speeds", "EngineSpeed"),
    "MotorSpeed": ("PLANT_Speeds", "MotorSpeed"),
    "EngineSpeedTarget": ("ECU_Status", "EngineSpeedTarget"),
    "EngineTorqueReq": ("ECU_Command", "EngineTorqueReq"),
    "MotorTorqueReq": ("ECU_Command", "MotorTorqueReq"),
    "ClutchForceReq": ("ECU_Command", "ClutchForceReq"),
    "ClutchTorque": ("PLANT_Torques", "ClutchTorque"),
    "VehicleSpeed": ("PLANT_Speeds", "VehicleSpeed"),
    "ClutchState": ("PLANT_Speeds", "ClutchState"),
    "DriveMode": ("ECU_Command", "DriveMode"),
}
COLUMNS = ("t", *SOURCES, "TargetSpeed", "Jerk")


class JerkFilter:
    """d/dt of the low-passed acceleration, one sample per control step."""

    def __init__(self, control_s: float) -> None:
        self.control_s = control_s  # the DBC's control period: one Step
        self.b, self.a = butterworth2(control_s, JERK_CUTOFF_HZ)
        self._x: tuple[float, float] | None = None
        self._y = (0.0, 0.0)
        self._k: int | None = None

    def step(self, accel: float, k: int) -> float | None:
        """Jerk [m/s^3] at step k (None for the first sample)."""
        if self._x is None or self._k is None or k <= self._k:
            self._x, self._y, self._k = (accel, accel), (accel, accel), k  # start at rest
            return None
        (b0, b1, b2), (a1, a2) = self.b, self.a
        (x1, x2), (y1, y2) = self._x, self._y
        y = b0 * accel + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
        jerk = (y - y1) / (self.control_s * (k - self._k))
        self._x, self._y, self._k = (accel, x1), (y, y1), k
        return jerk


class Timeline:
    """Rows of COLUMNS, the last HISTORY_S seconds; `seq` counts every row ever appended and
    `run` every new time base, so a client asks for what it has not seen yet."""

    def __init__(self, dbc: Dbc, drive_cycle: Sequence[Sequence[float]] | None = None) -> None:
        self.drive_cycle = [(float(t), float(v)) for t, v in drive_cycle] if drive_cycle \
            else None
        self.control_s = dbc.control_period_ns / 1e9
        self.phase = StepPhase(dbc.step_modulo, dbc.control_steps("PLANT_Heartbeat"),
                               dbc.control_period_ns)
        self.restart_steps = round(RESTART_S / self.control_s)
        self.rows: deque[list[float | None]] = deque(
            maxlen=round(HISTORY_S / (ROW_STEPS * self.control_s)))
        self.seq = 0
        self.run = 0
        self.reset()

    def reset(self) -> None:
        """A new run (or a corrected time base): forget the rows and the step count."""
        self.clock = StepClock(self.phase, synchronised=True, realtime=True)
        self.latest: dict[str, float] = {}
        self.rows.clear()
        self.run += 1
        self.k: int | None = None
        self._last_k: int | None = None  # the last k known, kept while not synchronised
        self._row_k: int | None = None
        self._jerk = JerkFilter(self.control_s)
        self._peak: float | None = None
        self._steps: deque[tuple[int, int]] = deque()  # (arrival ns, k) of the last second

    @property
    def t(self) -> float | None:
        """The run's time at the latest PLANT_Speeds [s], None while unknown."""
        return None if self.k is None else self.k * self.control_s

    def pace(self) -> float | None:
        """Simulated seconds per wall second over the last second (a lockstep run plays
        faster than real time), None without two steps to go by."""
        if len(self._steps) < 2 or self._steps[-1][0] == self._steps[0][0]:
            return None
        (t0, k0), (t1, k1) = self._steps[0], self._steps[-1]
        return (k1 - k0) * self.control_s / ((t1 - t0) / 1e9)

    def on_values(self, message: str, values: dict[str, float], arrival_ns: int) -> None:
        """A frame that passed every check."""
        for column, (source, signal) in SOURCES.items():
            if source == message:
                self.latest[column] = values[signal]
        if message == "PLANT_Torques":
            self.latest["VehicleAccel"] = values["VehicleAccel"]
        elif message == "PLANT_Heartbeat":
            self.clock.on_heartbeat(arrival_ns)
        elif message == "PLANT_Speeds":
            self._on_step(int(values["Step"]), arrival_ns)

    def _on_step(self, step: int, arrival_ns: int) -> None:
        if self.clock.behind(step, arrival_ns):  # a late or replayed frame
            return
        k = self.clock.on_speeds(step, arrival_ns)
        if k is None:
            self.k = None  # not synchronised (yet): no time axis
            return
        if self._last_k is not None and not 0 < k - self._last_k <= self.restart_steps:
            clock = self.clock
            self.reset()  # the count was corrected (a join under way) or a new run began
            self.clock = clock
        self.k = self._last_k = k
        self._steps.append((arrival_ns, k))
        while self._steps[0][0] < arrival_ns - PACE_WINDOW_NS:
            self._steps.popleft()
        jerk = self._jerk.step(self.latest["VehicleAccel"], k) \
            if "VehicleAccel" in self.latest else None
        if jerk is not None and (self._peak is None or abs(jerk) > abs(self._peak)):
            self._peak = jerk
        if self._row_k is None or k // ROW_STEPS != self._row_k // ROW_STEPS:
            self._append(k)  # the first step of each 10 ms seen: rows stay on the grid

    def _append(self, k: int) -> None:
        t = k * self.control_s
        target = target_speed_kmh(self.drive_cycle, t) if self.drive_cycle else None
        row: list[float | None] = [round(t, 3), *(self.latest.get(c) for c in SOURCES),
                                   None if target is None else round(target, 3),
                                   None if self._peak is None else round(self._peak, 3)]
        self.rows.append(row)
        self.seq += 1
        self._row_k, self._peak = k, None

    def rows_since(self, run: int, seq: int) -> tuple[list[list[float | None]], bool]:
        """(rows a client with (run, seq) has not seen, whether it must clear what it has)."""
        if run != self.run:
            return list(self.rows), True
        new = min(self.seq - seq, len(self.rows))
        return (list(self.rows)[-new:] if new > 0 else []), False
