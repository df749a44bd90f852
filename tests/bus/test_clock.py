"""Lateness statistics and the pacer's deadline grid, with injected clocks (no real waiting)."""

from __future__ import annotations

from hevhil.harness.supervisor import Child
from hevhil.runtime.clock import LatenessStats, Pacer, realtime_setup

MS = 1_000_000


def test_percentiles_max_and_overruns_from_injected_times() -> None:
    stats = LatenessStats(MS)
    for k, late in enumerate([0] * 98 + [300_000, 2 * MS]):
        stats.record(k * MS, k * MS + late)
    assert stats.percentile_ns(50) == 0
    assert stats.percentile_ns(99) == 300_000
    assert stats.max_ns == 2 * MS
    assert stats.overruns == 1
    summary = stats.summary()
    assert summary["steps"] == 100 and summary["lateness_max_us"] == 2000.0


def test_early_start_counts_as_zero_lateness() -> None:
    stats = LatenessStats(MS)
    assert stats.record(10 * MS, 9 * MS) == 0
    assert stats.summary()["lateness_p50_us"] == 0.0


def test_a_host_that_makes_steps_seconds_late_holds_a_bounded_number_of_bins() -> None:
    # An hour on a loaded host: steps up to 2.4 s late, every microsecond a different value.
    stats = LatenessStats(MS, keep=1000)
    late_us = [(k * 7919) % 2_400_000 for k in range(300_000)]  # spread over 0..2.4 s
    for k, us in enumerate(late_us):
        stats.record(k * MS, k * MS + us * 1000)
    assert stats.bins_held < 12_000  # 1 us bins alone would hold about 300,000
    ordered = sorted(late_us)
    for q in (50, 99):
        exact_us = ordered[-(-len(ordered) * q // 100) - 1]
        assert 0.99 * exact_us <= stats.percentile_ns(q) / 1000 <= exact_us  # within 1 %
    window = stats.close_window()
    assert window["steps"] == 300_000 and window["lateness_max_us"] == max(late_us)


def test_below_10_ms_the_bins_keep_the_microsecond() -> None:
    stats = LatenessStats(MS, keep=10)
    for k, us in enumerate(range(0, 10_000, 3)):
        stats.record(k * MS, k * MS + us * 1000 + 999)  # the ns below the us are dropped
    assert stats.percentile_ns(50) == 4_998_000 and stats.percentile_ns(100) == 9_999_000


def test_empty_stats_are_zero() -> None:
    assert LatenessStats(MS).summary()["lateness_p99_us"] == 0.0


class FakeClock:
    """Time advances only when slept on or read (each read costs `read_cost_ns`)."""

    def __init__(self, now: int = 0, read_cost_ns: int = 10_000) -> None:
        self.now, self.read_cost_ns, self.sleeps = now, read_cost_ns, []

    def __call__(self) -> int:
        self.now += self.read_cost_ns
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += round(seconds * 1e9)


def test_pacer_sleeps_then_spins_to_absolute_deadlines() -> None:
    clock = FakeClock()
    pacer = Pacer(MS, spin_ns=200_000, clock=clock, sleep=clock.sleep)
    pacer.start(0)
    assert [pacer.wait() for _ in range(5)] == [0, 1, 2, 3, 4]
    assert clock.now >= 4 * MS  # it never returned before a deadline
    # Each wait slept to about 200 us before its deadline, then spun: no sleep past it.
    assert all(0 < s <= 0.001 for s in clock.sleeps[1:])
    assert pacer.stats.overruns == 0 and pacer.stats.max_ns <= 3 * clock.read_cost_ns


def test_a_stall_is_an_overrun_and_the_grid_does_not_drift() -> None:
    clock = FakeClock()
    pacer = Pacer(MS, clock=clock, sleep=clock.sleep)
    pacer.start(0)
    pacer.wait()
    clock.now += int(3.5 * MS)  # the step's work took 3.5 periods
    late = [pacer.wait() for _ in range(3)]
    assert late == [1, 2, 3]  # the late steps ran back to back, none skipped
    # Steps 1 and 2 started 2.5 and 1.5 periods late (overruns); step 3 only half a period.
    assert pacer.stats.overruns == 2
    assert MS // 2 <= pacer.stats.samples[3] < MS
    pacer.wait()  # step 4 is back on the grid at 4 ms: no drift
    assert pacer.deadline_ns(4) == 4 * MS and pacer.stats.samples[4] < 100_000


def _say_realtime_setup() -> int:
    print(realtime_setup())
    return 0


def test_realtime_setup_reports_in_one_line() -> None:
    # in a fork: the scheduling policy it asks for must not become the test process's own
    child = Child("realtime_setup", target=_say_realtime_setup)
    assert child.wait(30) == 0, child.tail()
    (line,) = child.lines
    assert "SCHED_FIFO" in line and "timer slack" in line


def test_overruns_in_the_first_second_are_counted_apart() -> None:
    from hevhil.runtime.clock import LatenessStats
    from hevhil.runtime.nodes import timing_line

    stats = LatenessStats(period_ns=1_000_000)
    for k in range(3000):  # steps 0-999 are the first second; 3 late there, 2 later
        late = k in (0, 1, 2, 1500, 2500)
        stats.record(k * 1_000_000, k * 1_000_000 + (2_000_000 if late else 10_000))
    figures = stats.summary()
    assert figures["overruns"] == 5 and figures["overruns_first_s"] == 3
    assert timing_line(figures).endswith("overruns 5 (3 in the first second)")
    clean = LatenessStats(period_ns=1_000_000)
    clean.record(0, 10_000)
    assert timing_line(clean.summary()).endswith("overruns 0")
