"""Long runs: the drive cycle repeats exactly, a cycle that cannot repeat is refused at start-up,
lateness keeps bounded memory, and a lockstep run of three laps of a short cycle goes EV ->
hybrid -> EV each lap with every step and counter accounted for in its log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from long_runs import short_config

from hevhil.analysis.logcheck import check_log
from hevhil.canio.bus import free_udp_port
from hevhil.cli import main as hevhil_main
from hevhil.config import load_config
from hevhil.errors import ConfigError
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.clock import LatenessStats
from hevhil.runtime.drive_cycle import DriveCycle, check_laps
from hevhil.runtime.laps import Laps

MS = 1_000_000


def test_the_cycle_repeats_on_its_lap_to_the_resolution_of_the_time_itself() -> None:
    cycle = DriveCycle(load_config().scenario.drive_cycle)
    assert cycle.lap_s == 45.0 and cycle.lap_time(45.0) == 45.0  # a lap's end is its own
    dt = 0.002
    steps = round(cycle.lap_s / dt)
    for k in range(1, steps, 97):  # lap 1 against lap 80 (an hour), step for step
        t1, t80 = k * dt, (k + 79 * steps) * dt
        assert cycle.lap_time(t80) == pytest.approx(cycle.lap_time(t1), abs=1e-9)
        assert cycle.target(t80)[0] == pytest.approx(cycle.target(t1)[0], abs=1e-9)
        assert cycle.lap_of(t80) == 79
    assert cycle.lap_time(80 * 45.0) == 45.0 and cycle.lap_of(80 * 45.0) == 79
    assert cycle.speeds_kmh([44.0, 89.0])[1] == pytest.approx(cycle.speed_kmh(44.0))


def test_repeating_a_cycle_that_does_not_end_where_it_starts_is_refused() -> None:
    open_cycle = [[0.0, 0.0], [10.0, 20.0]]
    assert check_laps(open_cycle, 10.0, 0.002, "scenario.yaml") == 1  # one lap: fine
    with pytest.raises(ConfigError) as caught:
        check_laps(open_cycle, 25.0, 0.002, "scenario.yaml")
    assert str(caught.value) == ("scenario.yaml: drive_cycle: a run of 25 s repeats the 10 s "
                                 "cycle, which ends at 20 km/h but starts at 0 km/h: end it "
                                 "where it starts, or run at most 10 s")
    with pytest.raises(ConfigError, match="not a whole number of 2 ms control steps"):
        check_laps([[0.0, 0.0], [10.0005, 0.0]], 30.0, 0.002, "scenario.yaml")


def test_hevhil_run_refuses_a_plan_longer_than_the_lap_it_is_replayed_in(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = tmp_path / "plan.yaml"
    plan.write_text("steps:\n  - {at: 50.0, for: 1.0, action: drop, message: ECU_Command}\n")
    assert hevhil_main(["run", "--repeat", "2", "--faults", str(plan)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"hevhil: error: {plan}: the plan ends at 51 s, after the 45 s lap it is "
                   "replayed in (a run of 2 laps)")


def test_lateness_keeps_its_memory_bounded_and_each_window_its_own_figures() -> None:
    stats = LatenessStats(MS, keep=1000)
    for k in range(5000):
        stats.record(k * MS, k * MS + (k % 100) * 1000)  # 0..99 us late
    assert len(stats.samples) == 1000 and stats.count == 5000
    assert stats.percentile_ns(50) == 49_000 and stats.percentile_ns(99) == 98_000
    window = stats.close_window()
    assert window["steps"] == 5000 and window["lateness_max_us"] == 99.0
    stats.record(0, 2 * MS)  # one overrun in the next window
    assert stats.close_window() == {"steps": 1, "lateness_p50_us": 2000.0,
                                    "lateness_p99_us": 2000.0, "lateness_max_us": 2000.0,
                                    "overruns": 1}
    exact = LatenessStats(MS)
    for late in (5, 1, 3):
        exact.record(0, late)
    assert exact.percentile_ns(50) == 3  # below `keep`: exact, to the ns


def test_laps_book_each_mode_change_with_its_time_in_the_lap() -> None:
    laps = Laps("plant", 11.0, 11_000, 2)
    for t, mode in ((0.001, "EV"), (2.5, "ENGINE_START"), (3.9, "HYBRID"), (7.8, "EV")):
        laps.mode(mode, t, 20.0)
    laps.mode("EV", 9.0, 12.0)  # no change: not booked
    record = laps.close(11.0, safe_entries=0)
    assert [name for _t, name, _v in record["modes"]] == ["EV", "ENGINE_START", "HYBRID", "EV"]
    assert record["lap"] == 1 and record["safe_entries"] == 0 and "rss_kib" in record
    laps.mode("ENGINE_START", 13.5, 20.0)
    second = laps.close(22.0)
    assert second["modes"] == [[0.0, "EV", None], [2.5, "ENGINE_START", 20.0]]
    assert laps.step(22_000) and not laps.step(21_999)


@pytest.mark.slow
def test_three_laps_in_lockstep_go_ev_hybrid_ev_each_with_every_step_in_the_log(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log, summary = tmp_path / "run.log", tmp_path / "run.json"
    status = hevhil_main(["run", "--clock", "lockstep", "--repeat", "3", "--config",
                          str(short_config(tmp_path)), "-i", "udp_multicast", "--bus-kwargs",
                          f"port={free_udp_port()}", "--log", str(log), "--summary",
                          str(summary)])
    err = capsys.readouterr().err
    assert status == 0, err[-2000:]
    result = json.loads(summary.read_text())
    n_control = 3 * 5500
    for node in ("plant", "ecu"):
        laps = result[f"{node}_laps"]["laps"]
        assert [lap["lap"] for lap in laps] == [1, 2, 3]
        for lap in laps:
            names = [name for _t, name, _v in lap["modes"]]
            assert names[-6:] == ["ENGINE_START", "SPEED_SYNC", "CLUTCH_SLIP", "CLUTCH_LOCK",
                                  "HYBRID", "EV"], (node, lap["lap"], names)
            assert lap["modes"][-1][2] < 20.0 - 3.0  # back to EV below V_e_max - hysteresis
    assert result["ecu_control_steps"] == n_control and result["plant_steps"] == 2 * n_control
    assert err.count("plant: lap ") == 3 and "plant: lap 3/3 at t=33.000 s: " in err
    checked = check_log(log, load_dbc()).summary()
    assert checked["PLANT_Speeds_step"] == {"steps": n_control, "gaps": 0, "missing": 0,
                                            "repeats": 0}  # the 8-bit Step wrapped 64 times
    assert checked["ECU_Command_step"]["gaps"] == 0
    for name, counts in checked["by_message"].items():  # 4-bit alive counters, thousands of laps
        assert counts.get("initial") == 1 and not any(
            counts.get(k) for k in ("lost", "repeated", "wrong_sequence", "crc")), name
    ended = json.loads((tmp_path / "run.log.json").read_text())["ended"]
    assert ended["exit_status"] == 0 and ended["frames"] == checked["frames"]
