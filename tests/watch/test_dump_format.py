"""`hevhil dump` prints candump's default line (can-utils candump.c + lib.c), byte for byte."""

from __future__ import annotations

import io
import subprocess
import sys
import threading

import can
import pytest
from cantools.logreader import Parser
from traffic import frames

from hevhil.protocol.dbc import load_dbc
from hevhil.tools.dump import CandumpFormatter, decoded, dump


def std(can_id: int, data: bytes, **kw: object) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False, **kw)


@pytest.mark.parametrize(("msg", "line"), [
    # `candump vcan0` after `cansend vcan0 0B1#123456789ABCDEF0` and friends:
    (std(0x0B1, bytes.fromhex("123456789ABCDEF0")), "  vcan0  0B1   [8]  12 34 56 78 9A BC DE F0"),
    (std(0x123, bytes.fromhex("DEADBEEF")), "  vcan0  123   [4]  DE AD BE EF"),
    (std(0x7FF, b""), "  vcan0  7FF   [0] "),
    (std(0x123, b"", is_remote_frame=True, dlc=0), "  vcan0  123   [0]  remote request"),
])
def test_standard_frames_match_candump(msg: can.Message, line: str) -> None:
    assert CandumpFormatter("vcan0").line(msg) == line


def test_extended_frame_then_standard_frames_are_indented_as_candump_does() -> None:
    formatter = CandumpFormatter("vcan0")
    assert formatter.line(std(0x0A0, b"\x01")) == "  vcan0  0A0   [1]  01"
    extended = can.Message(arbitration_id=0x12345678, data=b"\x01\x02", is_extended_id=True)
    assert formatter.line(extended) == "  vcan0  12345678   [2]  01 02"
    assert formatter.line(std(0x0A0, b"\x01")) == "  vcan0       0A0   [1]  01"


def test_interface_name_is_right_aligned_to_the_widest() -> None:
    assert CandumpFormatter("can1", width=5).line(std(0x1, b"\xff")) == "   can1  001   [1]  FF"


def test_decode_appends_what_cantools_decode_single_line_prints() -> None:
    dbc = load_dbc()
    msg = next(m for _, m in frames(dbc, 1) if m.arbitration_id == 0x0B1)
    line = CandumpFormatter("vcan0").line(msg)
    ours = line + decoded(dbc.db, msg)
    theirs = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line",
                             str(dbc.path)], input=line + "\n", capture_output=True, text=True,
                            check=True, timeout=60).stdout.rstrip("\n")
    assert ours == theirs
    assert ours.endswith("VehicleSpeed: 20.0 km/h, ClutchState: SLIPPING)")


def test_dump_prints_count_frames_from_a_bus() -> None:
    dbc = load_dbc()
    with can.Bus(interface="virtual", channel="dump-test") as rx, \
            can.Bus(interface="virtual", channel="dump-test") as tx:
        sent = [m for _, m in frames(dbc, 3)]
        sender = threading.Thread(target=lambda: [tx.send(m) for m in sent])
        sender.start()
        out = io.StringIO()
        assert dump(rx, CandumpFormatter("vcan0"), out, count=len(sent), duration_s=10) \
            == len(sent)
        sender.join()
    lines = out.getvalue().splitlines()
    assert lines == [CandumpFormatter("vcan0").line(m) for m in sent]
    # cantools' reader of candump output reads every line back to the same frame
    parsed = [frame for _, frame in Parser(io.StringIO(out.getvalue())).iterlines()]
    assert [(f.frame_id, f.data) for f in parsed] == \
        [(m.arbitration_id, bytes(m.data)) for m in sent]


def test_decode_prints_values_in_their_dbc_resolution() -> None:
    """9.2 km/h is raw 184 x 0.05, which decodes as 9.200000000000001: dump prints 9.2."""
    from hevhil.protocol.codec import Encoder

    dbc = load_dbc()
    signals = {"EngineSpeed": 1262.25, "MotorSpeed": 1262.25, "VehicleSpeed": 9.2,
               "ClutchState": 1}
    msg = Encoder(dbc, "PLANT_Speeds").encode(signals, 0)
    assert dbc.message("PLANT_Speeds").decode(msg.data)["VehicleSpeed"] != 9.2  # the artefact
    text = decoded(dbc.db, msg)
    assert "VehicleSpeed: 9.2 km/h" in text and "EngineSpeed: 1262.25 rpm" in text


def test_resolution_takes_the_offset_and_small_scales_too() -> None:
    from hevhil.tools.monitor.state import to_resolution

    assert to_resolution(0.5800000000000001, 0.01) == 0.58
    assert to_resolution(-39.5, 1.0, -40.5) == -39.5   # offset's digit kept
    assert to_resolution(1.2300000000000002e-05, 1e-06) == 1.23e-05
    assert to_resolution(7, 0.1) == 7                   # integers stay as they are
