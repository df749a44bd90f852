"""The worst-case frame length bound, checked against real bit streams, and the DBC's 40% budget."""

from __future__ import annotations

import random
from pathlib import Path

import cantools
import pytest

from hevhil.protocol.uds.catalog import FUNCTIONAL_REQUEST_ID, PHYSICAL_REQUEST_ID, RESPONSE_ID
from hevhil.tools.busload import (
    DIAGNOSTIC_BUDGET,
    BusLoadError,
    bus_load,
    diagnostic_headroom,
    diagnostic_load,
    frame_bits_worst_case,
    main,
    render,
)

DBC_PATH = Path(__file__).resolve().parents[1] / "dbc" / "hev_powertrain.dbc"
TAIL_BITS = 13  # CRC delimiter, ACK slot and delimiter, EOF, interframe space: never stuffed


def _bits(value: int, width: int) -> list[int]:
    return [(value >> shift) & 1 for shift in range(width - 1, -1, -1)]


def _crc15(bits: list[int]) -> int:
    crc = 0
    for bit in bits:
        feedback = bit ^ (crc >> 14)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= 0x4599
    return crc


def _stuffed_length(bits: list[int]) -> int:
    """Length after inserting a complement bit after every run of five equal bits."""
    length, run, last = 0, 0, None
    for bit in bits:
        length += 1
        run = run + 1 if bit == last else 1
        last = bit
        if run == 5:
            length += 1
            last, run = 1 - bit, 1
    return length


def wire_bits(can_id: int, data: bytes, extended: bool) -> int:
    """Bits a data frame really takes: SOF..CRC stuffed, then the fixed tail (ISO 11898-1)."""
    if extended:
        header = ([0] + _bits(can_id >> 18, 11) + [1, 1] + _bits(can_id & 0x3FFFF, 18)
                  + [0, 0, 0])
    else:
        header = [0] + _bits(can_id, 11) + [0, 0, 0]
    header += _bits(len(data), 4)
    payload = header + [bit for byte in data for bit in _bits(byte, 8)]
    return _stuffed_length(payload + _bits(_crc15(payload), 15)) + TAIL_BITS


def test_bound_matches_the_published_formula() -> None:
    # Davis et al. 2007 quote 55 + 10 s bits (11-bit ID) and 80 + 10 s (29-bit ID) for s = 8.
    assert frame_bits_worst_case(8) == 135
    assert frame_bits_worst_case(8, extended=True) == 160
    assert frame_bits_worst_case(0) == 55


@pytest.mark.parametrize("extended", [False, True])
def test_no_real_frame_exceeds_the_bound(extended: bool) -> None:
    rng = random.Random(20240816)
    id_bits = 29 if extended else 11
    runs_of_five = bytes.fromhex("07c1f07c1f07c1f0")  # 00000 11111 00000 ... across bytes
    patterns = [bytes(8), b"\xff" * 8, b"\x0f" * 8, b"\xf0" * 8, runs_of_five]
    frames = [(0, pattern[:dlc]) for pattern in patterns for dlc in range(9)]
    frames += [(rng.getrandbits(id_bits), rng.randbytes(rng.randint(0, 8))) for _ in range(3000)]
    header = 54 if extended else 34
    most_stuff = 0
    for can_id, data in frames:
        actual = wire_bits(can_id, data, extended)
        assert actual <= frame_bits_worst_case(len(data), extended), (hex(can_id), data.hex())
        most_stuff = max(most_stuff, actual - (header + 8 * len(data) + TAIL_BITS))
    # The frames above do stuff heavily, so the check is not vacuous.
    bound_stuff = frame_bits_worst_case(8, extended) - (header + 64 + TAIL_BITS)
    assert most_stuff >= bound_stuff // 2


def test_dlc_outside_classical_can_is_refused() -> None:
    with pytest.raises(BusLoadError, match="DLC 9"):
        frame_bits_worst_case(9)


def test_project_dbc_stays_within_the_40_percent_budget() -> None:
    result = bus_load(cantools.database.load_file(DBC_PATH))
    assert result.bitrate == 500_000  # the DBC's own Baudrate attribute
    assert result.unscheduled == ()
    assert result.load == pytest.approx(sum(f.bits_per_s for f in result.frames) / 500_000)
    assert 0 < result.load <= 0.40


def test_load_scales_inversely_with_bitrate() -> None:
    db = cantools.database.load_file(DBC_PATH)
    assert bus_load(db, 1_000_000).load == pytest.approx(bus_load(db, 500_000).load / 2)


DBC_TWO_MESSAGES = """VERSION ""
BU_: A
BO_ 1 Cyclic: 8 A
 SG_ X : 0|8@1+ (1,0) [0|255] "" A
BO_ 2 Event: 2 A
 SG_ Y : 0|8@1+ (1,0) [0|255] "" A
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_ "GenMsgCycleTime" BO_ 1 10;
"""


def test_messages_without_cycle_time_are_listed_not_counted() -> None:
    result = bus_load(cantools.database.load_string(DBC_TWO_MESSAGES), bitrate=125_000)
    assert [frame.name for frame in result.frames] == ["Cyclic"]
    assert result.unscheduled == ("Event",)
    assert result.load == pytest.approx(135 * 100 / 125_000)


def test_missing_bitrate_is_one_clear_error() -> None:
    with pytest.raises(BusLoadError, match="Baudrate"):
        bus_load(cantools.database.load_string(DBC_TWO_MESSAGES))


def test_cli_prints_the_table_and_fails_cleanly_on_a_missing_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main([str(DBC_PATH)]) == 0
    out = capsys.readouterr().out
    assert "ECU_Command" in out and "worst-case stuffing" in out
    missing = tmp_path / "none.dbc"
    assert main([str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "none.dbc" in err


def test_diagnostic_traffic_is_budgeted_beside_the_cyclic_load() -> None:
    result = bus_load(cantools.database.load_file(DBC_PATH))
    request, answer = diagnostic_load(50)
    assert (request.frame_id, answer.frame_id) == (0x7E0, 0x7E8)
    # one 8-byte frame each way per request: 2 x 135 bits x 50/s = 2.7 % of 500 kbit/s
    assert (request.bits_per_s + answer.bits_per_s) / result.bitrate == pytest.approx(0.027)
    fits = diagnostic_headroom(result)
    assert fits * 270 / 500_000 <= DIAGNOSTIC_BUDGET < (fits + 1) * 270 / 500_000
    assert fits >= 50  # a tester at 50 requests/s fits in the diagnostic budget
    assert "UDS                  at 50 requests/s: 2.70% of its own 3% budget (room for 55 " \
        "requests/s); cyclic 39.09% of 40%; both 41.79%" in render(result, 50)


def test_the_diagnostic_ids_lose_arbitration_to_every_dbc_message() -> None:
    """Why diagnostics have a budget of their own: on CAN the lowest ID wins, and every cyclic
    frame's ID is below the tester's and the ECU's."""
    db = cantools.database.load_file(DBC_PATH)
    assert max(m.frame_id for m in db.messages) < min(FUNCTIONAL_REQUEST_ID,
                                                       PHYSICAL_REQUEST_ID, RESPONSE_ID)
