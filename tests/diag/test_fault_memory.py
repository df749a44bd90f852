"""The fault memory's status byte through the ISO 14229-1 lifecycle, and the DTC table the DBC
gives: per received message, with codes that read as the message's CAN ID."""

from __future__ import annotations

import pytest

from ecu_node.diag.fault_memory import FaultContext, FaultMemory
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds import dtcs

CONTEXT = FaultContext(time_s=3.0, mode=4, vehicle_speed_kmh=21.0)


@pytest.fixture
def memory() -> FaultMemory:
    return FaultMemory(dtcs.dtc_table(load_dbc()))


def test_codes_are_printed_as_sae_j2012_with_the_failure_type() -> None:
    assert dtcs.dtc_text(0xD0B187) == "U10B1-87"
    assert dtcs.dtc_text(dtcs.SAFE_STATE) == "P1A00-00"
    assert dtcs.dtc_text(0x4123_45) == "C0123-45"
    assert dtcs.message_code(0x7FF, dtcs.FTB_CRC) == 0xD7FF83


def test_the_table_has_three_checks_per_received_message_and_the_node_faults() -> None:
    dbc = load_dbc()
    table = dtcs.dtc_table(dbc)
    received = dbc.received_by("ECU")
    names = [dtc.name for dtc in table]
    assert len(received) == 4 and len(table) == 3 * 4 + 3
    for message in received:
        for check, ftb in (("timeout", 0x87), ("crc", 0x83), ("counter", 0x82)):
            [dtc] = [d for d in table if d.name == f"{message.name}.{check}"]
            assert dtc.text == f"U1{message.frame_id:03X}-{ftb:02X}"
            assert dtc.message_id == message.frame_id
    assert {"dbc_mismatch", "safe_state", "loop_overruns"} <= set(names)
    assert [d.message_id for d in table if d.name == "dbc_mismatch"] == [0x700]


def test_a_dbc_with_other_messages_gives_other_codes(tmp_path) -> None:
    text = load_dbc().path.read_text(encoding="utf-8").replace("BO_ 177 PLANT_Speeds",
                                                                "BO_ 421 PLANT_Speeds")
    text = text.replace(" 177 ", " 421 ")
    (tmp_path / "other.dbc").write_text(text, encoding="utf-8")
    names = {d.name: d.text for d in dtcs.dtc_table(load_dbc(tmp_path / "other.dbc"))}
    assert names["PLANT_Speeds.timeout"] == "U11A5-87"  # 421 = 0x1A5


def test_status_through_fail_pass_and_a_new_operation_cycle(memory: FaultMemory) -> None:
    code = memory.codes[0]
    assert memory.status(code) == 0x50  # never tested since the last clear, nor this cycle
    memory.report(code, False, CONTEXT)
    assert memory.status(code) == 0x00  # tested and passed
    memory.report(code, True, CONTEXT)
    assert memory.status(code) == 0x2F
    memory.report(code, False, CONTEXT)
    assert memory.status(code) == 0x2E
    memory.new_operation_cycle()  # it failed in the cycle that ended: still pending
    assert memory.status(code) == 0x6C
    memory.report(code, False, CONTEXT)
    assert memory.status(code) == 0x2C
    memory.new_operation_cycle()  # a whole cycle tested and passed: no longer pending
    assert memory.status(code) == 0x68  # confirmed and failed-since-clear remain


def test_an_untested_cycle_keeps_pending(memory: FaultMemory) -> None:
    code = memory.codes[0]
    memory.report(code, True, CONTEXT)
    memory.new_operation_cycle()
    memory.new_operation_cycle()  # the second cycle never ran the test
    assert memory.status(code) & dtcs.PENDING


def test_snapshots_name_the_message_or_none(memory: FaultMemory) -> None:
    safe = next(c for c in memory.codes if memory.definition(c).name == "safe_state")
    timeout = memory.codes[0]
    memory.report(safe, True, CONTEXT)
    memory.report(timeout, True, CONTEXT)
    assert memory.snapshots(safe)[dtcs.SNAPSHOT_FIRST].message_id == 0xFFFF
    assert memory.snapshots(timeout)[dtcs.SNAPSHOT_LATEST].message_id == \
        memory.definition(timeout).message_id
    memory.report(safe, False, CONTEXT)
    memory.report(safe, True, CONTEXT, message_id=0x0B0)  # the node names what went invalid
    assert memory.snapshots(safe)[dtcs.SNAPSHOT_LATEST].message_id == 0x0B0


def test_occurrences_saturate_at_255(memory: FaultMemory) -> None:
    code = memory.codes[0]
    for _ in range(300):
        memory.report(code, True, CONTEXT)
        memory.report(code, False, CONTEXT)
    assert memory.occurrences(code) == 255


def test_clearing_an_unknown_group_changes_nothing(memory: FaultMemory) -> None:
    code = memory.codes[0]
    memory.report(code, True, CONTEXT)
    assert memory.clear(0x123456) is False
    assert memory.status(code) == 0x2F
