"""The fault monitors: the node's per-step health figures become DTC reports, with nothing
missed between two calls and nothing set for what is not a fault."""

from __future__ import annotations

import pytest

from ecu_node.diag.fault_memory import FaultContext, FaultMemory
from ecu_node.diag.monitors import FaultMonitors, MessageHealth
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds import dtcs

CONTEXT = FaultContext(time_s=1.0, mode=0, vehicle_speed_kmh=0.0)
HEALTHY = MessageHealth(timed_out=False, timeouts=0, crc_errors=0, counter_errors=0)


@pytest.fixture
def setup() -> tuple[FaultMemory, FaultMonitors, dict[str, int]]:
    table = dtcs.dtc_table(load_dbc())
    memory = FaultMemory(table)
    return memory, FaultMonitors(memory, table, threshold=2, window_steps=10), \
        {d.name: d.code for d in table}


def _failed(memory: FaultMemory) -> set[str]:
    return {memory.definition(code).name for code, _ in memory.matching(dtcs.TEST_FAILED)}


def _step(monitors: FaultMonitors, step: int, speeds: MessageHealth = HEALTHY,
          safe: bool = False, safe_entries: int = 0, mismatch: bool | None = None,
          overruns: int = 0) -> None:
    monitors.update(CONTEXT, {"PLANT_Speeds": speeds, "PLANT_Torques": HEALTHY}, safe,
                    safe_entries, mismatch, overruns, step)


def test_a_healthy_step_sets_nothing_and_completes_the_tests(setup) -> None:
    memory, monitors, codes = setup
    _step(monitors, 0)
    assert _failed(memory) == set()
    assert memory.status(codes["PLANT_Speeds.timeout"]) == 0x00  # tested, passed
    assert memory.status(codes["dbc_mismatch"]) == dtcs.STATUS_AFTER_CLEAR  # no heartbeat yet


def test_errors_between_two_calls_fail_that_call_only(setup) -> None:
    memory, monitors, _ = setup
    _step(monitors, 0)
    _step(monitors, 1, MessageHealth(False, 1, crc_errors=3, counter_errors=1))
    # a timeout that began and ended between the two calls is not missed either
    assert _failed(memory) == {"PLANT_Speeds.timeout", "PLANT_Speeds.crc",
                               "PLANT_Speeds.counter"}
    _step(monitors, 2, MessageHealth(False, 1, crc_errors=3, counter_errors=1))
    assert _failed(memory) == set()  # passed again; the history stays in the status
    assert memory.matching(dtcs.CONFIRMED) != []


def test_timeout_safe_state_and_mismatch_follow_their_present_state(setup) -> None:
    memory, monitors, _ = setup
    _step(monitors, 0, MessageHealth(True, 1, 0, 0), safe=True, safe_entries=1, mismatch=True)
    assert _failed(memory) == {"PLANT_Speeds.timeout", "safe_state", "dbc_mismatch"}
    _step(monitors, 1, MessageHealth(False, 1, 0, 0), safe_entries=1, mismatch=False)
    assert _failed(memory) == set()
    _step(monitors, 2, MessageHealth(False, 1, 0, 0), safe_entries=2)  # in and out between
    assert _failed(memory) == {"safe_state"}


def test_overruns_fail_a_window_above_the_threshold(setup) -> None:
    memory, monitors, codes = setup
    overrun = codes["loop_overruns"]
    for step, total in enumerate([0, 1, 2, 2, 2, 2, 2, 2, 2, 2]):  # 2 in the first window
        _step(monitors, step, overruns=total)
    _step(monitors, 10, overruns=2)  # the window closed within the threshold
    assert memory.status(overrun) == 0x00
    _step(monitors, 11, overruns=5)  # 3 in the second window: failed at once
    assert memory.status(overrun) & dtcs.TEST_FAILED
    _step(monitors, 20, overruns=5)  # the third window starts; the second had failed
    assert memory.status(overrun) & dtcs.TEST_FAILED
    _step(monitors, 30, overruns=5)
    assert not memory.status(overrun) & dtcs.TEST_FAILED
