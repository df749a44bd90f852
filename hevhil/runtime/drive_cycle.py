"""The drive cycle: a piecewise-linear target speed, the one interpolator of the project.

The ECU's driver follows it (`target`: speed and slope in SI), the plant node and the
in-process harness record it beside the run (`speed_kmh`), and a trace rebuilt from a log
puts it on its time grid (`speeds_kmh`). Scalar look-ups use :mod:`bisect` on plain lists (a
numpy call per scalar costs microseconds in the 2 ms control step); the arithmetic of
`speed_kmh` is `np.interp`'s (slope times the distance from the left point, plus that
point's value), so the scalar and the array forms agree to the bit.
"""

from __future__ import annotations

import functools
from bisect import bisect_right
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

KMH = 1.0 / 3.6  # m/s per km/h


class DriveCycle:
    """Target speed from ``(t [s], v [km/h])`` points, linear in between, held at the ends."""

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

    @property
    def initial_kmh(self) -> float:
        """The speed at the first point [km/h] (where a run starts)."""
        return self._v_kmh[0]

    def _segment(self, t: float) -> int:
        """The index of the point at or before t: -1 before the first."""
        return bisect_right(self._t, t) - 1

    def target(self, t: float) -> tuple[float, float]:
        """Target ``(speed [m/s], acceleration [m/s^2])`` at time t (slope right-continuous)."""
        i = self._segment(t)
        if i < 0:
            return self._v[0], 0.0
        if i >= len(self._slopes):
            return self._v[-1], 0.0
        return self._v[i] + self._slopes[i] * (t - self._t[i]), self._slopes[i]

    def speed(self, t: float) -> float:
        """Target speed [m/s] at time t."""
        return self.target(t)[0]

    def accel(self, t: float) -> float:
        """Target acceleration [m/s^2] at time t."""
        return self.target(t)[1]

    def speed_kmh(self, t: float) -> float:
        """Target speed [km/h] at time t, as ``np.interp`` computes it."""
        i = self._segment(t)
        if i < 0:
            return self._v_kmh[0]
        if i >= len(self._slopes_kmh):
            return self._v_kmh[-1]
        return self._slopes_kmh[i] * (t - self._t[i]) + self._v_kmh[i]

    def speeds(self, t: ArrayLike) -> NDArray[np.float64]:
        """Target speeds [m/s] for an array of times."""
        return np.asarray(np.interp(np.asarray(t, dtype=float), self._t, self._v))

    def speeds_kmh(self, t: ArrayLike) -> NDArray[np.float64]:
        """Target speeds [km/h] for an array of times."""
        return np.asarray(np.interp(np.asarray(t, dtype=float), self._t, self._v_kmh))


def _slopes(t: list[float], v: list[float]) -> list[float]:
    return [(v1 - v0) / (t1 - t0) for t0, t1, v0, v1 in zip(t, t[1:], v, v[1:], strict=False)]


def target_speed_kmh(points: Sequence[Sequence[float]], t: float) -> float:
    """The target speed [km/h] at t of the cycle through `points` (one cycle built per
    distinct list of points, so a loop that passes the scenario's points pays once)."""
    return _cycle(tuple((float(x), float(y)) for x, y in points)).speed_kmh(t)


@functools.lru_cache(maxsize=16)
def _cycle(points: tuple[tuple[float, float], ...]) -> DriveCycle:
    return DriveCycle(points)
