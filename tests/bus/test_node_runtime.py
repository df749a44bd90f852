"""The node runtime's clock: cyclic frames on absolute deadlines, and the loop's period taken
from the DBC (by the nodes and the in-process harness alike), or the DBC refused when its
control messages disagree."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support.dbc_variants import SHIPPED, with_cycle_times

from hevhil.cli import main
from hevhil.config import load_config
from hevhil.errors import DbcError
from hevhil.harness.simulate import simulate
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.nodes import Cyclic, LoopTiming

MS = 1_000_000


def test_a_cyclic_frame_is_due_on_its_grid() -> None:
    cyclic = Cyclic(100 * MS)
    due = [t for t in range(0, 350 * MS, MS) if cyclic.due(t)]
    assert due == [0, 100 * MS, 200 * MS, 300 * MS]


def test_after_a_stall_a_cyclic_frame_is_sent_once_and_stays_on_its_grid() -> None:
    cyclic = Cyclic(100 * MS)
    assert cyclic.due(0)
    assert cyclic.due(350 * MS)  # three deadlines missed while stalled: one frame, no burst
    assert not cyclic.due(351 * MS) and not cyclic.due(399 * MS)
    assert cyclic.due(400 * MS)  # the next one on the grid, not 100 ms after the late one


def test_the_loop_runs_at_the_dbc_control_period(tmp_path: Path) -> None:
    shipped = LoopTiming.from_dbc(load_dbc(SHIPPED))
    assert (shipped.control_ns, shipped.steps_per_control) == (2 * MS, 2)
    slower = load_dbc(with_cycle_times(tmp_path, PLANT_Torques=4, PLANT_Speeds=4,
                                       ECU_Command=4))
    timing = LoopTiming.from_dbc(slower)
    assert (timing.control_ns, timing.steps_per_control) == (4 * MS, 4)
    assert timing.control_steps(1.0) == 250 and timing.step_time(250) == pytest.approx(1.0)
    assert slower.control_steps("PLANT_Heartbeat") == 250


def test_control_messages_that_disagree_are_refused_naming_both_cycle_times(
        tmp_path: Path) -> None:
    path = with_cycle_times(tmp_path, ECU_Command=4)
    with pytest.raises(DbcError) as caught:
        load_dbc(path)
    text = str(caught.value)
    assert text.startswith(f'{path}: message "ECU_Command": GenMsgCycleTime 4 ms, but '
                           "PLANT_Speeds has 2 ms") and "\n" not in text


def test_a_slow_message_off_the_control_grid_is_refused(tmp_path: Path) -> None:
    path = with_cycle_times(tmp_path, PLANT_Status=101)
    with pytest.raises(DbcError, match='"PLANT_Status": GenMsgCycleTime 101 ms is not a whole '
                                       r"number of control steps \(PLANT_Speeds: 2 ms\)"):
        load_dbc(path)


def test_the_in_process_harness_runs_at_the_dbc_control_period(tmp_path: Path) -> None:
    """`hevhil simulate` follows the DBC as the nodes do: at a 4 ms control period the plant
    still steps every 1 ms, and the ECU's command changes only every fourth step."""
    slower = load_dbc(with_cycle_times(tmp_path, PLANT_Torques=4, PLANT_Speeds=4,
                                       ECU_Command=4))
    trace = simulate(load_config(), "III", dbc=slower, duration_s=2.0).trace
    assert len(trace["t"]) == 2000 and np.allclose(np.diff(trace["t"]), 0.001)
    changed = np.flatnonzero(np.diff(trace["MotorTorqueReq"])) + 1  # first sample of a command
    assert len(changed) > 100 and set(changed % 4) == {0}


def test_simulate_refuses_a_dbc_it_cannot_run_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = with_cycle_times(tmp_path, ECU_Command=4)
    assert main(["simulate", "--dbc", str(path), "--case", "III"]) == 2
    err = capsys.readouterr().err
    assert err == (f'hevhil: error: {path}: message "ECU_Command": GenMsgCycleTime 4 ms, but '
                   "PLANT_Speeds has 2 ms: the messages sent every control step (PLANT_Torques, "
                   "PLANT_Speeds, ECU_Command) share one cycle time\n")
