"""The benchmarks still run (`python -m benchmarks --quick`) and their JSON has every section
with numbers in it. No timing is asserted: the figures of a smoke run mean nothing."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(value)


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("bench")
    done = subprocess.run([sys.executable, "-m", "benchmarks", "--quick", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=240, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (out / "bench.md").read_text(encoding="utf-8").startswith("## Benchmarks")
    return json.loads((out / "bench.json").read_text(encoding="utf-8"))


def test_machine_is_recorded(bench: dict) -> None:
    machine = bench["machine"]
    assert machine["cpu"] and machine["cores"] >= 1 and machine["kernel"]
    assert len(machine["load_start"]) == 3 and len(machine["load_end"]) == 3


def test_loop_lateness_has_our_loops_beside_cyclictest(bench: dict) -> None:
    rows = bench["loop_lateness"]["rows"]
    loops = {(r["loop"], r["policy"].split(":")[0]) for r in rows if "error" not in r}
    assert {("plant", "other"), ("ecu", "other")} <= loops
    for row in rows:
        if row["loop"] in ("plant", "ecu"):
            assert all(_number(row[k]) for k in ("p50_us", "p99_us", "p99.9_us", "max_us"))
            assert row["overruns"] >= 0


def test_sensor_to_actuator_and_measured_bus_load(bench: dict) -> None:
    probe = bench["realtime"]["probe"]
    assert probe["answered"] > 0
    assert _number(probe["answer_arrived"]["p50_us"]) and _number(probe["answer_arrived"]["p99_us"])
    measured = bench["bus_load"]["measured"]
    assert _number(measured["frames_per_s"]) and _number(measured["bits_per_s"])
    assert _number(bench["bus_load"]["static"]["load_pct"])


def test_speed_sections(bench: dict) -> None:
    assert {r["case"] for r in bench["speed"]["in_process"]} == {"I", "II", "III"}
    assert all(_number(r["x_realtime"]) for r in bench["speed"]["in_process"])
    assert _number(bench["lockstep"]["x_realtime"])
    for row in bench["speed"]["ecu_step"]:
        assert _number(row["p50_us"]) and _number(row["p99_us"]) and row["replay_matches_run"]


def test_codec_has_every_message(bench: dict) -> None:
    rows = bench["codec"]["rows"]
    assert len(rows) == 7
    keys = ("ours_encode_e2e_us", "cantools_encode_us", "ours_decode_check_us",
            "cantools_decode_us")
    assert all(_number(r[k]) for r in rows for k in keys)


def test_memory_of_each_node(bench: dict) -> None:
    memory = bench["memory"]
    for node in ("plant node (lockstep)", "ecu node (lockstep)"):
        assert memory[node] > 0


def test_dashboard_section_has_both_conditions_or_says_why_not(bench: dict) -> None:
    dashboard = bench["dashboard"]
    if "skipped" in dashboard:  # no Chromium or Playwright on this machine
        assert "install" in dashboard["skipped"]
        return
    for name in ("off", "on"):
        assert dashboard[f"plant_lateness_{name}"]["n"] > 0
    opened = dashboard["open"]
    assert all(_number(opened[k]) for k in ("dashboard_cpu_pct", "chromium_cpu_pct",
                                            "updates_per_s", "page_kib"))


def test_first_second_runs_with_and_without_the_warm_up(tmp_path: Path) -> None:
    out = tmp_path / "first.json"
    done = subprocess.run([sys.executable, "-m", "benchmarks.first_second", "--runs", "1",
                           "--seconds", "1", "--json", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=240, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(out.read_text(encoding="utf-8"))
    assert sorted(row["warm_up"] for row in result["rows"]) == [False, True]
    for row in result["rows"]:
        assert "error" not in row, row
        assert _number(row["plant"]["overruns_first_s"]) and _number(row["ecu"]["overruns"])
        said = "warm-up done" if row["warm_up"] else "warm-up skipped"
        assert row["plant"]["said"].startswith(said) and row["ecu"]["said"].startswith(said)
    assert result["with_warm_up"]["runs"] == result["without_warm_up"]["runs"] == 1


def test_a_failed_row_of_our_own_loops_fails_the_benchmarks_but_a_missing_tool_does_not(
        ) -> None:
    from benchmarks.cli import broken

    rows = [{"loop": "cyclictest", "policy": "fifo", "error": "cyclictest missing"},
            {"loop": "plant", "policy": "fifo", "p50_us": 1.0}]
    assert broken({"loop_lateness": {"rows": rows}}) == []
    rows.append({"loop": "ecu", "policy": "fifo", "error": "ForeignBench: ..."})
    assert broken({"loop_lateness": {"rows": rows}, "codec": {"error": "boom"}}) == [
        "codec", "loop_lateness/ecu (fifo)"]
