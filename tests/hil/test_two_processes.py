"""The HIL over CAN: plant and ECU as two real processes on udp_multicast, each test on a port
of its own: lockstep equals in-process, a short real-time run, a killed node."""

from __future__ import annotations

import json
import math
import os
import signal
from collections.abc import Iterator
from pathlib import Path

import pytest
from support.dbc_variants import with_cycle_times
from support.procs import bus_flags, child

from hevhil.canio.bus import free_udp_port
from hevhil.cli import main as hevhil_main
from hevhil.config import load_config
from hevhil.config.paths import default_config_dir
from hevhil.harness import runner
from hevhil.harness.simulate import simulate
from hevhil.harness.supervisor import Child
from hevhil.protocol.dbc import CONTROL_MESSAGES
from hevhil.runtime.node_cli import EXIT_OK, EXIT_SAFE_STATE

FLOAT_NOISE = 1e-9
METRICS = ("friction_loss_kj", "max_jerk", "max_velocity_error_pct", "slip_start_s",
           "slip_end_s")


def run_json(capsys: pytest.CaptureFixture[str], *argv: str,
             statuses: tuple[int, ...] = (EXIT_OK,)) -> dict:
    status = hevhil_main(["run", "-i", "udp_multicast", "--bus-kwargs",
                          f"port={free_udp_port()}", *argv, "--json"])
    out = capsys.readouterr()
    assert status in statuses, out.err[-2000:]
    result = json.loads(out.out)
    result["status"] = status
    return result


def assert_same(ours: float | None, theirs: float) -> None:
    if theirs is None or (isinstance(theirs, float) and math.isnan(theirs)):
        assert ours is None
    else:
        assert ours == pytest.approx(theirs, rel=FLOAT_NOISE, abs=FLOAT_NOISE)


def in_process(duration_s: float | None = None):
    return simulate(load_config(default_config_dir()), "III", duration_s=duration_s)


def test_short_lockstep_run_ends_in_the_in_process_state(capsys) -> None:
    result = run_json(capsys, "--clock", "lockstep", "--case", "III", "--duration", "3")
    reference = in_process(3.0)
    final = result["plant_final"]
    assert final["VehicleSpeed"] > 0.5  # it did drive off: the comparison is not of zeros
    assert_same(final["VehicleSpeed"] / 3.6, float(reference.trace["v"][-1]))
    assert_same(final["MotorSpeed"] * math.pi / 30, float(reference.trace["w_m"][-1]))
    assert result["plant_timing"]["steps"] == 3000 and result["ecu_timing"]["steps"] == 1500
    assert result["ecu_bus"]["messages"]["PLANT_Speeds"]["ok"] == 1499  # plus the initial
    # A clean run: neither node went safe, and the safety record says so.
    assert result["plant_safety"]["safe_entries"] == 0 and result["ecu_safety"]["safe_entries"] == 0
    assert result["plant_faults"] is None and result["ecu_faults"] is None
    # Lockstep has no deadline: the ECU's answers are timed, none counts as an overrun.
    ecu = result["ecu_timing"]
    assert ecu["paced"] is False and ecu["overruns"] == 0 and ecu["period_us"] == 2000
    assert ecu["warm_up"] is None and result["plant_timing"]["warm_up"] is None
    assert 0 < ecu["lateness_p50_us"] <= ecu["lateness_max_us"]


@pytest.mark.slow
def test_full_lockstep_case_iii_equals_the_in_process_metrics(capsys) -> None:
    result = run_json(capsys, "--clock", "lockstep", "--case", "III")
    reference = in_process().summary()
    assert not math.isnan(reference["slip_start_s"]), "the scenario must include the slip"
    for key in METRICS:
        assert_same(result[key], reference[key])


def test_a_dbc_with_4_ms_control_steps_drives_both_loops_at_4_ms(capsys, tmp_path) -> None:
    dbc = with_cycle_times(tmp_path, **dict.fromkeys(CONTROL_MESSAGES, 4))
    result = run_json(capsys, "--clock", "lockstep", "--duration", "1", "--dbc", str(dbc))
    assert result["plant_timing"]["steps"] == 1000  # 1 ms plant steps, as ever
    assert result["ecu_timing"]["steps"] == 250 and result["ecu_timing"]["period_us"] == 4000
    assert result["ecu_bus"]["messages"]["PLANT_Speeds"]["ok"] == 249  # plus the initial


def test_a_dbc_whose_control_messages_disagree_is_refused_before_a_node_starts(
        capsys, tmp_path) -> None:
    dbc = with_cycle_times(tmp_path, ECU_Command=4)
    assert hevhil_main(["run", "--clock", "lockstep", "--dbc", str(dbc)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hevhil: error: ")
    assert 'message "ECU_Command": GenMsgCycleTime 4 ms, but PLANT_Speeds has 2 ms' in err


def test_short_realtime_run_tracks_the_speed_and_reports_timing(capsys) -> None:
    # A loaded host can miss 3 control cycles in a row near the end; the run then rightly
    # ends in the safe state (status 3), and its timing report is still what is checked here.
    result = run_json(capsys, "--clock", "realtime", "--duration", "4",
                      statuses=(EXIT_OK, EXIT_SAFE_STATE))
    if result["status"] == EXIT_SAFE_STATE:
        assert result["plant_safety"]["safe_entries"] + result["ecu_safety"]["safe_entries"] > 0
    plant, ecu = result["plant_timing"], result["ecu_timing"]
    assert plant["steps"] == 4000 and plant["paced"] is True
    for timing in (plant, ecu):  # each warmed up before the plant's clock started
        assert timing["warm_up"].startswith("warm-up done, "), timing["warm_up"]
        assert " start-up objects frozen; memory " in timing["warm_up"]
    assert 0 <= plant["lateness_p50_us"] <= plant["lateness_p99_us"] <= plant["lateness_max_us"]
    assert 0 <= plant["overruns"] <= plant["steps"]
    # The ECU answered nearly every trigger (UDP on one host loses next to nothing at 500 Hz).
    assert ecu["steps"] >= 0.9 * 2000
    assert 0 <= ecu["lateness_p50_us"] <= ecu["lateness_max_us"]
    tracking = result["tracking"]
    assert tracking["final_target_kmh"] > 3.0  # the drive cycle ramps up from t = 1 s
    assert tracking["max_speed_error_kmh"] < 0.5 * tracking["final_target_kmh"]


def _children(pid: int) -> dict[str, int]:
    """Module name -> pid of the node processes whose parent is `pid` (from /proc)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"-m" in argv:
            found[argv[argv.index(b"-m") + 1].decode()] = int(entry.name)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.fixture()
def long_run() -> Iterator[Child]:
    """`hevhil run` of a long lockstep scenario as a real process, killed at teardown."""
    port = free_udp_port()
    proc = child("hevhil.cli", "run", "--clock", "lockstep", "--duration", "600",
                 *bus_flags(port), name="hevhil run")
    try:
        proc.wait_for("plant: t=1 s", timeout_s=60)
        yield proc
    finally:
        proc.kill()  # its nodes go with it: the test checks they did


@pytest.mark.parametrize("victim", ["ecu_node", "plant_node"])
def test_killing_one_node_fails_the_run_within_seconds(long_run: Child, victim: str) -> None:
    nodes = _children(long_run.pid)
    assert set(nodes) == {"ecu_node", "plant_node"}
    os.kill(nodes[victim], signal.SIGKILL)
    long_run.wait_for(f"{victim} was killed by SIGKILL", timeout_s=5)
    assert long_run.wait(10) == 1
    assert not any(_alive(pid) for pid in nodes.values())


def test_sigterm_stops_both_nodes_with_no_orphan(long_run: Child) -> None:
    nodes = _children(long_run.pid)
    long_run.signal(signal.SIGTERM)
    long_run.wait_for("stopping both nodes", timeout_s=5)
    assert long_run.wait(10) == 128 + signal.SIGTERM
    assert not any(_alive(pid) for pid in nodes.values())


def test_a_node_with_a_missing_dbc_says_so_in_one_line(tmp_path, capsys) -> None:
    from plant_node.__main__ import main

    assert main(["--dbc", str(tmp_path / "none.dbc"), "--clock", "lockstep"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "none.dbc: cannot read DBC" in err


def test_the_human_summary_names_a_safe_state_only_when_one_was_entered() -> None:
    timing = {"steps": 10, "lateness_p50_us": None, "steps_per_s": 100.0, "period_us": 2000.0}
    result = {"case": "III", "clock": "lockstep", "plant_timing": timing, "ecu_timing": timing,
              "plant_safety": {"safe_entries": 2}, "ecu_safety": {"safe_entries": 0}}
    text = runner.render(result)
    assert "plant safety: entered its safe state 2 times" in text
    assert "ecu safety" not in text and "--clock lockstep gives" not in text  # lockstep: no hint
    text = runner.render({**result, "clock": "realtime",
                          "plant_timing": {**timing, "lateness_p50_us": 1.0, "lateness_p99_us": 3e3,
                                           "lateness_max_us": 9e3, "overruns": 40}})
    assert "this host did not keep the 2 ms loop" in text


def test_a_fault_runs_summary_shows_the_rejected_frames_and_blames_the_faults() -> None:
    timing = {"steps": 10, "lateness_p50_us": 1.0, "lateness_p99_us": 3e3,
              "lateness_max_us": 9e3, "overruns": 40, "period_us": 2000.0}
    result = {"case": "III", "clock": "realtime", "plant_timing": timing, "ecu_timing": timing,
              "plant_safety": {"safe_entries": 1}, "ecu_safety": {"safe_entries": 0},
              "plant_faults": {"dropped": 260, "by_message": {"ECU_Command": {"dropped": 260}}},
              "plant_bus": {"messages": {"ECU_Command": {"ok": 10, "crc": 120,
                                                         "wrong_sequence": 3, "frames_lost": 7,
                                                         "timeout": 1},
                                         "ECU_Status": {"ok": 5}},
                            "receive_errors": {"junk": 4}},
              "ecu_bus": {"messages": {"PLANT_Speeds": {"ok": 9, "repeated": 12}}}}
    lines = runner.render(result).splitlines()
    assert "  plant in-line faults: ECU_Command dropped 260" in lines
    assert ("  plant rejected: ECU_Command crc 120, wrong_sequence 3, frames lost 7, timeouts 1; "
            "junk datagrams 4") in lines
    assert "  ecu rejected: PLANT_Speeds repeated 12" in lines
    text = "\n".join(lines)
    # the faults first; with overruns in a realtime run the host's timing is named beside
    assert ("the safe states follow the faults above; with overruns too, some may be this "
            "host's timing") in text
    assert "this host did not keep" not in text
    quiet = {**timing, "overruns": 0}
    text = runner.render({**result, "plant_timing": quiet, "ecu_timing": quiet})
    assert "(the safe states follow the faults above: the events say which" in text


def test_frames_only_missed_are_no_fault_and_a_short_runs_n_a_says_why() -> None:
    timing = {"steps": 4000, "lateness_p50_us": 1.0, "lateness_p99_us": 3e3,
              "lateness_max_us": 9e3, "overruns": 40, "overruns_first_s": 30,
              "period_us": 2000.0}
    result = {"case": "III", "clock": "realtime", "plant_timing": timing, "ecu_timing": timing,
              "plant_steps": 4000, "slip_start_s": math.nan, "slip_end_s": math.nan,
              "plant_safety": {"safe_entries": 2}, "ecu_safety": {"safe_entries": 0},
              "plant_bus": {"messages": {"ECU_Command": {"ok": 10, "timeout": 2}}}}
    text = runner.render(result)
    assert "  plant missed: ECU_Command timeouts 2" in text.splitlines()
    assert "this host did not keep the 2 ms loop" in text and "follow the faults" not in text
    assert "overruns 40 (30 in the first second)" in text
    assert "(n/a: the clutch never slipped in III's run (it ends at t=4.00 s)" in text
