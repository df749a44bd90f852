"""Real-time pacing on absolute deadlines, and the statistics of how late each step started.

`Pacer` waits for deadline k = t0 + k * period (integer ns, never accumulated, so no drift):
it sleeps until `spin_ns` before the deadline, then spins on the clock for the last stretch,
because a sleep's wake-up is only as precise as the kernel's timer slack. A step that starts
a full period or more late is an overrun; the pacer does not skip deadlines, it runs the
late steps back to back so simulated time stays on the grid, and counts them.

`LatenessStats` is pure (times are passed in) so it is unit-tested without a clock.
`realtime_setup()` asks for SCHED_FIFO and a 1 ns timer slack and reports in one line what
it got; neither is required (an unprivileged container gets neither).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import time
from array import array
from collections.abc import Callable

PR_SET_TIMERSLACK = 29  # linux/prctl.h
DEFAULT_SPIN_NS = 200_000
FIFO_PRIORITY = 10  # low among RT priorities: above normal tasks, below kernel IRQ threads


class LatenessStats:
    """Lateness of each step start against its deadline, in ns; overruns counted."""

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self.samples = array("q")
        self.overruns = 0

    def record(self, deadline_ns: int, started_ns: int) -> int:
        """Book one step that was due at `deadline_ns` and started at `started_ns`."""
        lateness = max(0, started_ns - deadline_ns)
        self.samples.append(lateness)
        if lateness >= self.period_ns:
            self.overruns += 1
        return lateness

    def percentile_ns(self, q: float) -> int:
        """Nearest-rank percentile (q in 0..100) of the lateness; 0 before any sample."""
        if not self.samples:
            return 0
        ordered = sorted(self.samples)
        rank = max(1, -(-len(ordered) * q // 100))  # ceil without floats' rounding surprises
        return int(ordered[int(rank) - 1])

    @property
    def max_ns(self) -> int:
        return max(self.samples, default=0)

    def summary(self) -> dict[str, float | int]:
        """JSON-friendly figures in microseconds."""
        return {"steps": len(self.samples), "period_us": self.period_ns / 1e3,
                "lateness_p50_us": self.percentile_ns(50) / 1e3,
                "lateness_p99_us": self.percentile_ns(99) / 1e3,
                "lateness_max_us": self.max_ns / 1e3, "overruns": self.overruns}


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
