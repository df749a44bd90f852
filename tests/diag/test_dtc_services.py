"""ReadDTCInformation and ClearDiagnosticInformation, asked by udsoncan: a fault reported by the
node appears with its status bits and snapshot, counts its occurrences and is cleared."""

from __future__ import annotations

import pytest
import udsoncan
from uds_bench import Link
from udsoncan.exceptions import NegativeResponseException

NRC = udsoncan.Response.Code
SPEEDS_TIMEOUT = 0xD0B187  # U10B1-87: PLANT_Speeds (0x0B1) missing, as the README lists it
FAILED_SINCE_CLEAR = 0x2D  # testFailed | pending | confirmed | failedSinceLastClear


def _snapshots(link: Link, code: int) -> dict[int, dict[int, int]]:
    dtc = link.client.get_dtc_snapshot_by_dtc_number(code, 0xFF).service_data.dtcs[0]
    records: dict[int, dict[int, int]] = {}
    for snap in dtc.snapshots:
        records.setdefault(snap.record_number, {})[snap.did] = snap.data[0]
    return records


def test_a_reported_fault_appears_with_its_status_and_snapshot(link: Link) -> None:
    client, bench = link.client, link.bench
    assert bench.code("PLANT_Speeds.timeout") == SPEEDS_TIMEOUT
    assert client.get_number_of_dtc_by_status_mask(FAILED_SINCE_CLEAR).service_data.dtc_count == 0
    bench.memory.report(SPEEDS_TIMEOUT, True, bench.context(time_s=12.34, mode=3,
                                                            vehicle_speed_kmh=19.5))
    answer = client.get_dtc_by_status_mask(FAILED_SINCE_CLEAR).service_data
    assert answer.status_availability.get_byte_as_int() == 0x7F
    [dtc] = answer.dtcs
    status = dtc.status
    assert dtc.id == SPEEDS_TIMEOUT
    assert (status.test_failed, status.test_failed_this_operation_cycle, status.pending,
            status.confirmed, status.test_failed_since_last_clear) == (True,) * 5
    assert not (status.test_not_completed_since_last_clear
                or status.test_not_completed_this_operation_cycle)
    # first and latest failure; time in ms, mode, speed in 0.01 km/h, the message's CAN ID
    expected = {0xFD10: 12340, 0xFD02: 3, 0xFD11: 1950, 0xFD12: 0x0B1}
    assert _snapshots(link, SPEEDS_TIMEOUT) == {1: expected, 2: expected}


def test_a_second_failure_counts_and_updates_only_the_latest_snapshot(link: Link) -> None:
    client, bench = link.client, link.bench
    bench.memory.report(SPEEDS_TIMEOUT, True, bench.context(time_s=1.0))
    bench.memory.report(SPEEDS_TIMEOUT, True, bench.context(time_s=1.5))  # still failed: same
    bench.memory.report(SPEEDS_TIMEOUT, False, bench.context(time_s=2.0))
    [dtc] = client.get_dtc_by_status_mask(FAILED_SINCE_CLEAR).service_data.dtcs
    assert dtc.status.get_byte_as_int() == 0x2E  # passed now: testFailed off, the history kept
    bench.memory.report(SPEEDS_TIMEOUT, True, bench.context(time_s=7.0))
    records = _snapshots(link, SPEEDS_TIMEOUT)
    assert (records[1][0xFD10], records[2][0xFD10]) == (1000, 7000)
    extended = client.get_dtc_extended_data_by_dtc_number(SPEEDS_TIMEOUT, 1).service_data
    assert extended.dtcs[0].extended_data[0].raw_data == bytes([2])  # occurrences


def test_clearing_resets_status_and_drops_snapshots(link: Link) -> None:
    client, bench = link.client, link.bench
    bench.memory.report(SPEEDS_TIMEOUT, True, bench.context())
    assert client.clear_dtc(0xFFFFFF).positive
    assert client.get_number_of_dtc_by_status_mask(FAILED_SINCE_CLEAR).service_data.dtc_count == 0
    every = client.get_dtc_by_status_mask(0xFF).service_data.dtcs
    assert len(every) == len(bench.table)
    assert {dtc.status.get_byte_as_int() for dtc in every} == {0x50}  # not completed since
    assert _snapshots(link, SPEEDS_TIMEOUT) == {}
    # a fault still present comes back at its next report
    bench.memory.report(SPEEDS_TIMEOUT, True, bench.context())
    assert client.get_number_of_dtc_by_status_mask(FAILED_SINCE_CLEAR).service_data.dtc_count == 1


def test_one_dtc_can_be_cleared_alone(fast_link: Link) -> None:
    client, bench = fast_link.client, fast_link.bench
    crc = bench.code("PLANT_Speeds.crc")
    for code in (SPEEDS_TIMEOUT, crc):
        bench.memory.report(code, True, bench.context())
    client.clear_dtc(crc)
    assert [d.id for d in client.get_dtc_by_status_mask(FAILED_SINCE_CLEAR).service_data.dtcs] \
        == [SPEEDS_TIMEOUT]


@pytest.mark.parametrize("call, args", [
    ("clear_dtc", (0x123456,)),  # no such DTC or group
    ("get_dtc_snapshot_by_dtc_number", (0x123456, 0xFF)),
    ("get_dtc_snapshot_by_dtc_number", (SPEEDS_TIMEOUT, 0x05)),  # records 1 and 2 only
    ("get_dtc_extended_data_by_dtc_number", (SPEEDS_TIMEOUT, 0x02)),  # record 1 only
])
def test_unknown_dtcs_and_records_are_out_of_range(fast_link: Link, call: str,
                                                   args: tuple) -> None:
    with pytest.raises(NegativeResponseException) as refused:
        getattr(fast_link.client, call)(*args)
    assert refused.value.response.code == NRC.RequestOutOfRange


def test_the_fault_memory_outlives_an_ecu_reset(fast_link: Link) -> None:
    client, bench = fast_link.client, fast_link.bench
    bench.memory.report(SPEEDS_TIMEOUT, True, bench.context())
    client.ecu_reset(1)
    bench.memory.new_operation_cycle()  # what the node does once its ECU logic restarted
    [dtc] = client.get_dtc_by_status_mask(FAILED_SINCE_CLEAR).service_data.dtcs
    assert dtc.status.confirmed and dtc.status.test_failed
    assert not dtc.status.test_failed_this_operation_cycle
