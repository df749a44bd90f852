"""Counts read as English: '1 step', '2 steps', in the lines the nodes and the run print."""

from __future__ import annotations

from hevhil.console import plural
from hevhil.runtime.laps import lap_line
from hevhil.runtime.nodes import timing_line


def test_plural() -> None:
    assert [plural(n, "step") for n in (0, 1, 2)] == ["0 steps", "1 step", "2 steps"]
    assert plural(1, "safe state") == "1 safe state" and plural(3, "entry", "entries") == \
        "3 entries"


def test_a_one_step_run_reads_1_step() -> None:
    assert timing_line({"steps": 1, "steps_per_s": 10.0}).startswith("1 step, not paced")
    paced = {"steps": 1, "lateness_p50_us": 1.0, "lateness_p99_us": 2.0,
             "lateness_max_us": 3.0, "overruns": 0}
    assert timing_line(paced).startswith("1 step, lateness")


def test_a_lap_line_counts_in_english() -> None:
    record = {"lap": 1, "t_end_s": 45.0, "modes": [(0.0, "EV", 0.0)], "safe_entries": 1,
              "events": 1, "lateness": {"steps": 5, "lateness_p99_us": 1.0,
                                        "lateness_max_us": 1000.0, "overruns": 1}}
    line = lap_line(record, 2)
    assert "1 overrun;" in line and "1 safe state, 1 event" in line


def test_a_lockstep_ecu_reads_as_response_times_against_no_deadline() -> None:
    answered = {"steps": 2, "lateness_p50_us": 70.0, "lateness_p99_us": 150.0,
                "lateness_max_us": 200.0, "overruns": 0, "paced": False}
    assert timing_line(answered) == ("2 steps, response p50 70 us, p99 150 us, max 200 us "
                                     "(lockstep: no deadline, so no overruns)")


def test_a_realtime_ecu_reads_as_response_times_like_its_own_line() -> None:
    answered = {"steps": 2, "lateness_p50_us": 70.0, "lateness_p99_us": 150.0,
                "lateness_max_us": 200.0, "overruns": 1, "response_p99_us": 150.0}
    assert timing_line(answered) == ("2 steps, response p50 70 us, p99 150 us, max 200 us, "
                                     "overruns 1")
