"""Real-time pacing on absolute deadlines, and the statistics of how late each step started.

`Pacer` waits for deadline k = t0 + k * period (integer ns, never accumulated, so no drift):
it sleeps until `spin_ns` before the deadline, then spins on the clock for the last stretch,
because a sleep's wake-up is only as precise as the kernel's timer slack. A step that starts
a full period or more late is an overrun; the pacer does not skip deadlines, it runs the
late steps back to back so simulated time stays on the grid, and counts them.

`LatenessStats` is pure (times are passed in) so it is unit-tested without a clock; its
memory stays bounded over an hour's run, however late a loaded host makes the steps (raw
samples up to a cap, then 1 us bins to 10 ms and 1 % bins above).
`WallClock` is the wall time a node's loop ran, however the loop ended.
`realtime_setup()` asks for SCHED_FIFO and a 1 ns timer slack and reports in one line what
it got; neither is required (an unprivileged container gets neither).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import os
import time
from array import array
from collections.abc import Callable

PR_SET_TIMERSLACK = 29  # linux/prctl.h
DEFAULT_SPIN_NS = 200_000
FIFO_PRIORITY = 10  # low among RT priorities: above normal tasks, below kernel IRQ threads
KEEP_SAMPLES = 120_000  # raw lateness samples kept (2 min at 1 kHz, 960 kB); then bins
EXACT_US = 10_000  # lateness binned to the us below 10 ms (five control periods) ...
BIN_RATIO = 1.01  # ... and above it in bins 1 % wide: about 1,200 more bins up to 17 min


class LatenessStats:
    """Lateness of each step start against its deadline, in ns; overruns counted.

    Memory stays bounded however long the run: the first `keep` samples are kept as they are
    (percentiles exact while the run has no more), and every sample goes into a bin, for the
    whole run and for the present window (a lap: `close_window()` gives its figures and starts
    the next). Bins are 1 us wide below `EXACT_US` and 1 % wide above it, so their number is
    bounded by the lateness's logarithm, not by the lateness (1 us bins alone held a key per
    distinct microsecond: 23 MiB in an hour on a host that made steps up to 2.3 s late).
    Beyond `keep` samples the percentiles come from the bins: to the us below 10 ms, within
    1 % above."""

    def __init__(self, period_ns: int, keep: int = KEEP_SAMPLES) -> None:
        self.period_ns = period_ns
        self.keep = keep
        self.samples = array("q")
        self.count = 0
        self.overruns = 0
        self.overruns_first_s = 0  # of them in the run's first second: start-up, told apart
        self._first_s_steps = max(1, 1_000_000_000 // period_ns)
        self.max_ns = 0
        self._bins: dict[int, int] = {}  # whole us -> samples, the whole run
        self._window: dict[int, int] = {}  # the same, since the window began
        self._window_max_ns = 0
        self._window_overruns = 0

    def record(self, deadline_ns: int, started_ns: int) -> int:
        """Book one step that was due at `deadline_ns` and started at `started_ns`."""
        lateness = max(0, started_ns - deadline_ns)
        self.count += 1
        if self.count <= self.keep:
            self.samples.append(lateness)
        key = bin_of(lateness // 1000)
        self._bins[key] = self._bins.get(key, 0) + 1
        self._window[key] = self._window.get(key, 0) + 1
        if lateness > self.max_ns:
            self.max_ns = lateness
        if lateness > self._window_max_ns:
            self._window_max_ns = lateness
        if lateness >= self.period_ns:
            self.overruns += 1
            self._window_overruns += 1
            if self.count <= self._first_s_steps:
                self.overruns_first_s += 1
        return lateness

    def percentile_ns(self, q: float) -> int:
        """Nearest-rank percentile (q in 0..100) of the lateness; 0 before any sample."""
        if not self.count:
            return 0
        if self.count == len(self.samples):
            ordered = sorted(self.samples)
            return int(ordered[_rank(len(ordered), q) - 1])
        return _binned(self._bins, self.count, q)

    def binned_percentile_ns(self, q: float) -> int:
        """The percentile from the bins (to the us below 10 ms, at the cost of the bins alone: no
        sort of the kept samples, so a loop can ask for it while it runs)."""
        return _binned(self._bins, self.count, q) if self.count else 0

    def summary(self) -> dict[str, float | int]:
        """JSON-friendly figures in microseconds."""
        return {"steps": self.count, "period_us": self.period_ns / 1e3,
                "lateness_p50_us": self.percentile_ns(50) / 1e3,
                "lateness_p99_us": self.percentile_ns(99) / 1e3,
                "lateness_max_us": self.max_ns / 1e3, "overruns": self.overruns,
                "overruns_first_s": self.overruns_first_s}

    @property
    def bins_held(self) -> int:
        """How many bins the whole run's figures hold (bounded: see the class)."""
        return len(self._bins)

    def close_window(self) -> dict[str, float | int]:
        """The figures since the last call (from the bins; max exact), and a new window."""
        count = sum(self._window.values())
        figures = {"steps": count,
                   "lateness_p50_us": float(_binned(self._window, count, 50) // 1000),
                   "lateness_p99_us": float(_binned(self._window, count, 99) // 1000),
                   "lateness_max_us": self._window_max_ns / 1e3,
                   "overruns": self._window_overruns}
        self._window, self._window_max_ns, self._window_overruns = {}, 0, 0
        return figures


def _rank(count: int, q: float) -> int:
    return int(max(1, -(-count * q // 100)))  # ceil without floats' rounding surprises


def bin_of(us: int) -> int:
    """The bin of a lateness in whole us: the us itself below EXACT_US, above it the number
    of 1 % steps past EXACT_US (offset by EXACT_US), so bins sort as the lateness does."""
    if us < EXACT_US:
        return us
    return EXACT_US + int(math.log(us / EXACT_US) / math.log(BIN_RATIO))


def bin_floor_us(key: int) -> int:
    """The lower edge, in us, of bin `key` (`bin_of`'s inverse at the edge)."""
    if key < EXACT_US:
        return key
    return math.ceil(EXACT_US * BIN_RATIO ** (key - EXACT_US) - 1e-6)


def _binned(bins: dict[int, int], count: int, q: float) -> int:
    """Nearest-rank percentile in ns (the bin's lower edge); 0 if empty."""
    if not count:
        return 0
    rank, seen = _rank(count, q), 0
    for key in sorted(bins):
        seen += bins[key]
        if seen >= rank:
            return bin_floor_us(key) * 1000
    return bin_floor_us(max(bins)) * 1000


class Pacer:
    """Waits for t0 + k * period; `clock` and `sleep` are injectable for tests."""

    def __init__(self, period_ns: int, spin_ns: int = DEFAULT_SPIN_NS,
                 clock: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.period_ns = period_ns
        self.spin_ns = spin_ns
        self.stats = LatenessStats(period_ns)
        self._clock, self._sleep = clock, sleep
        self.t0_ns = 0
        self.k = 0

    def start(self, t0_ns: int | None = None) -> None:
        """Set the grid's origin (default: now); the first deadline is t0 itself."""
        self.t0_ns = self._clock() if t0_ns is None else t0_ns
        self.k = 0

    def deadline_ns(self, k: int) -> int:
        return self.t0_ns + k * self.period_ns

    def wait(self) -> int:
        """Block until the next deadline; return its step index k (0, 1, 2 ...)."""
        deadline = self.deadline_ns(self.k)
        remaining = deadline - self._clock()
        if remaining > self.spin_ns:
            self._sleep((remaining - self.spin_ns) / 1e9)
        while self._clock() < deadline:
            pass  # spin: the last stretch is shorter than the sleep's jitter
        self.stats.record(deadline, self._clock())
        k, self.k = self.k, self.k + 1
        return k


class WallClock:
    """The wall time of a node's loop, `with` it: from its start to its end however it ends
    (a node stopped by a signal reports how long it ran), or to now while it runs; `on_end`
    is called as the loop ends (the laps' last memory reading)."""

    def __init__(self, on_end: Callable[[], None] = lambda: None) -> None:
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self._from: int | None = None
        self._on_end = on_end

    def from_ns(self, start_ns: int) -> WallClock:
        """Count from `start_ns` (a pacer's origin) rather than from entering."""
        self._from = start_ns
        return self

    def __enter__(self) -> WallClock:
        self.start_ns = self._from if self._from is not None else time.monotonic_ns()
        self.end_ns = None
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.end_ns = time.monotonic_ns()
        self._on_end()

    def seconds(self) -> float:
        if self.start_ns is None:
            return 0.0
        end = self.end_ns if self.end_ns is not None else time.monotonic_ns()
        return (end - self.start_ns) / 1e9


def realtime_setup() -> str:
    """Ask for SCHED_FIFO and 1 ns timer slack; one line saying what was granted."""
    parts = []
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
        parts.append(f"SCHED_FIFO priority {FIFO_PRIORITY}")
    except (AttributeError, OSError) as exc:
        reason = getattr(exc, "strerror", None) or type(exc).__name__
        parts.append(f"SCHED_FIFO not permitted ({reason}), normal scheduling")
    parts.append(_set_timer_slack(1))
    return "; ".join(parts)


def _set_timer_slack(slack_ns: int) -> str:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        if libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(slack_ns), 0, 0, 0) != 0:
            return f"timer slack unchanged ({os.strerror(ctypes.get_errno())})"
    except (OSError, AttributeError) as exc:
        return f"timer slack unchanged ({type(exc).__name__})"
    return f"timer slack {slack_ns} ns"
