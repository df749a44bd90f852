"""The drive cycle: a piecewise-linear target speed, the one interpolator of the project.

A run longer than the cycle repeats it: the cycle's last point ends a lap, and lap n's time
is t - n * lap (`lap_time`, t itself computed from the integer step count by every caller, so
the laps do not drift: the phase is exact to t's own rounding, 5e-13 s after an hour). A
cycle repeated that way must end at the speed it starts with (`check_laps`, at start-up).

The ECU's driver follows it (`target`: speed and slope in SI), the plant node and the
in-process harness record it beside the run (`speed_kmh`), and a trace rebuilt from a log
puts it on its time grid (`speeds_kmh`). The scalar look-ups are compiled kernels on the
cycle's `table` (rows TABLE_ROWS, one column per point), which the compiled ECU and the
in-process loop read too; the arithmetic of `speed_kmh` is `np.interp`'s (slope times the
distance from the left point, plus that point's value), so the scalar and the array forms
agree to the bit.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hevhil.compiled import jit
from hevhil.errors import ConfigError

KMH = 1.0 / 3.6  # m/s per km/h
# the table's rows: the points' times [s], speeds [m/s] and [km/h], and the slope of the
# segment each point starts [m/s^2] and [km/h per s] (zero from the last point on)
T, V, V_KMH, SLOPE, SLOPE_KMH = range(5)
TABLE_ROWS = ("t", "v", "v_kmh", "slope", "slope_kmh")


@jit
def _segment(table: np.ndarray, t: float) -> int:
    """The index of the point at or before t: -1 before the first."""
    return int(np.searchsorted(table[T], t, side="right")) - 1


@jit
def cycle_lap_time(table: np.ndarray, t: float) -> float:
    """The time within its lap of run time t, in (0, lap] after the first lap starts (the
    end of a lap is its last point, not the next lap's first)."""
    lap = table[T, table.shape[1] - 1]
    if t <= lap:
        return t
    phase = float(np.fmod(t, lap))  # exact, as math.fmod (which numba lacks)
    return phase if phase > 0.0 else lap


@jit
def cycle_target(table: np.ndarray, t: float) -> tuple[float, float]:
    """Target ``(speed [m/s], acceleration [m/s^2])`` at time t (slope right-continuous),
    the cycle repeated after its last point."""
    t = cycle_lap_time(table, t)
    i = _segment(table, t)
    last = table.shape[1] - 1
    if i < 0:
        return float(table[V, 0]), 0.0
    if i >= last:
        return float(table[V, last]), 0.0
    return float(table[V, i] + table[SLOPE, i] * (t - table[T, i])), float(table[SLOPE, i])


@jit
def cycle_speed_kmh(table: np.ndarray, t: float) -> float:
    """Target speed [km/h] at time t, as ``np.interp`` computes it (the cycle repeated)."""
    t = cycle_lap_time(table, t)
    i = _segment(table, t)
    last = table.shape[1] - 1
    if i < 0:
        return float(table[V_KMH, 0])
    if i >= last:
        return float(table[V_KMH, last])
    return float(table[SLOPE_KMH, i] * (t - table[T, i]) + table[V_KMH, i])


class DriveCycle:
    """Target speed from ``(t [s], v [km/h])`` points, linear in between, held before the
    first; after the last point the cycle repeats (one lap is the last point's time)."""

    def __init__(self, points: Sequence[Sequence[float]]) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or np.any(np.diff(pts[:, 0]) <= 0):
            raise ValueError("drive cycle: need >= 2 [t, v_kmh] points with t increasing")
        self._t = [float(x) for x in pts[:, 0]]
        self._v_kmh = [float(x) for x in pts[:, 1]]
        self._v = [v * KMH for v in self._v_kmh]
        # Slope of each segment [m/s^2] and [km/h per s]; zero outside the points.
        self._slopes = _slopes(self._t, self._v)
        self._slopes_kmh = _slopes(self._t, self._v_kmh)
        rows = (self._t, self._v, self._v_kmh, [*self._slopes, 0.0], [*self._slopes_kmh, 0.0])
        self.table = np.array(rows, dtype=float)

    @property
    def initial_kmh(self) -> float:
        """The speed at the first point [km/h] (where a run starts)."""
        return self._v_kmh[0]

    @property
    def lap_s(self) -> float:
        """One lap: the time of the last point."""
        return self._t[-1]

    def lap_time(self, t: float) -> float:
        """The time within its lap of run time t, in (0, lap] after the first lap starts
        (the end of a lap is its last point, not the next lap's first)."""
        return cycle_lap_time(self.table, float(t))

    def lap_of(self, t: float) -> int:
        """The lap (0, 1, ...) run time t falls in (the end of a lap belongs to it)."""
        return 0 if t <= self._t[-1] else math.ceil(t / self._t[-1]) - 1

    def target(self, t: float) -> tuple[float, float]:
        """Target ``(speed [m/s], acceleration [m/s^2])`` at time t (slope right-continuous)."""
        return cycle_target(self.table, float(t))

    def speed(self, t: float) -> float:
        """Target speed [m/s] at time t."""
        return self.target(t)[0]

    def accel(self, t: float) -> float:
        """Target acceleration [m/s^2] at time t."""
        return self.target(t)[1]

    def speed_kmh(self, t: float) -> float:
        """Target speed [km/h] at time t, as ``np.interp`` computes it."""
        return cycle_speed_kmh(self.table, float(t))

    def speeds(self, t: ArrayLike) -> NDArray[np.float64]:
        """Target speeds [m/s] for an array of times."""
        return np.asarray(np.interp(self._lap_times(t), self._t, self._v))

    def speeds_kmh(self, t: ArrayLike) -> NDArray[np.float64]:
        """Target speeds [km/h] for an array of times."""
        return np.asarray(np.interp(self._lap_times(t), self._t, self._v_kmh))

    def _lap_times(self, t: ArrayLike) -> NDArray[np.float64]:
        times = np.asarray(t, dtype=float)
        lap = self._t[-1]
        phase = np.fmod(times, lap)
        return np.where(times <= lap, times, np.where(phase > 0.0, phase, lap))


def check_laps(points: Sequence[Sequence[float]], duration_s: float, step_s: float,
               where: str) -> int:
    """The laps a run of `duration_s` makes of the cycle through `points` (a partial lap
    counts); ConfigError if it repeats a cycle that does not end where it starts, or whose
    lap is not a whole number of `step_s` steps (the laps would drift against the steps)."""
    cycle = DriveCycle(points)
    laps = max(1, math.ceil(duration_s / cycle.lap_s - 1e-9))
    if laps == 1:
        return 1
    first, last = cycle.speed_kmh(0.0), cycle.speed_kmh(cycle.lap_s)
    if abs(first - last) > 1e-9:
        raise ConfigError(f"{where}: drive_cycle: a run of {duration_s:g} s repeats the "
                          f"{cycle.lap_s:g} s cycle, which ends at {last:g} km/h but starts at "
                          f"{first:g} km/h: end it where it starts, or run at most "
                          f"{cycle.lap_s:g} s")
    steps = cycle.lap_s / step_s
    if abs(steps - round(steps)) > 1e-6:
        raise ConfigError(f"{where}: drive_cycle: its lap of {cycle.lap_s:g} s is not a whole "
                          f"number of {step_s * 1e3:g} ms control steps")
    return laps


def _slopes(t: list[float], v: list[float]) -> list[float]:
    return [(v1 - v0) / (t1 - t0) for t0, t1, v0, v1 in zip(t, t[1:], v, v[1:], strict=False)]


def target_speed_kmh(points: Sequence[Sequence[float]], t: float) -> float:
    """The target speed [km/h] at t of the cycle through `points` (one cycle built per
    distinct list of points, so a loop that passes the scenario's points pays once)."""
    return _cycle(tuple((float(x), float(y)) for x, y in points)).speed_kmh(t)


@functools.lru_cache(maxsize=16)
def _cycle(points: tuple[tuple[float, float], ...]) -> DriveCycle:
    return DriveCycle(points)
