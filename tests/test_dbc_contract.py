"""The DBC is the only contract between the nodes: two independent parsers must read it alike,
and it must carry what every frame needs (E2E layout, cycle times, value tables)."""

from __future__ import annotations

import re
from pathlib import Path

import canmatrix
import canmatrix.formats
import cantools
import pytest

from hevhil.protocol.dbc import load_dbc

DBC_PATH = Path(__file__).resolve().parents[1] / "dbc" / "hev_powertrain.dbc"
NODES = {"PLANT", "ECU"}


@pytest.fixture(scope="module")
def db() -> cantools.database.Database:
    return cantools.database.load_file(DBC_PATH, strict=True)


@pytest.fixture(scope="module")
def matrix() -> canmatrix.CanMatrix:
    return canmatrix.formats.loadp_flat(str(DBC_PATH))


def _cantools_view(db: cantools.database.Database) -> dict:
    return {
        m.frame_id: (m.name, m.length, m.is_extended_frame, tuple(m.senders), m.cycle_time, {
            s.name: (s.start, s.length, s.byte_order == "little_endian", s.is_signed,
                     float(s.scale), float(s.offset), float(s.minimum), float(s.maximum),
                     s.unit or "", tuple(s.receivers))
            for s in m.signals})
        for m in db.messages
    }


def _canmatrix_view(matrix: canmatrix.CanMatrix) -> dict:
    return {
        f.arbitration_id.id: (f.name, f.size, f.arbitration_id.extended, tuple(f.transmitters),
                              f.cycle_time, {
            s.name: (s.start_bit, s.size, s.is_little_endian, s.is_signed, float(s.factor),
                     float(s.offset), float(s.min), float(s.max), s.unit or "",
                     tuple(s.receivers))
            for s in f.signals})
        for f in matrix.frames
    }


def test_cantools_and_canmatrix_read_the_same_contract(db, matrix) -> None:
    ours = _cantools_view(db)
    assert len(ours) == len(db.messages) > 0
    assert _canmatrix_view(matrix) == ours


def test_value_tables_agree_between_parsers(db, matrix) -> None:
    for message in db.messages:
        frame = matrix.frame_by_id(canmatrix.ArbitrationId(message.frame_id))
        for signal in message.signals:
            theirs = {int(k): v for k, v in frame.signal_by_name(signal.name).values.items()}
            ours = {int(k): str(v) for k, v in (signal.choices or {}).items()}
            assert theirs == ours, f"{message.name}.{signal.name}"


def test_every_frame_is_standard_cyclic_and_between_the_two_nodes(db) -> None:
    for message in db.messages:
        assert not message.is_extended_frame and not message.is_fd, message.name
        assert message.cycle_time and message.cycle_time > 0, message.name
        assert len(message.senders) == 1 and message.senders[0] in NODES, message.name
        (other,) = NODES - set(message.senders)
        for signal in message.signals:
            assert signal.receivers == [other], f"{message.name}.{signal.name}"


def test_every_frame_has_the_e2e_profile2_layout(db) -> None:
    data_ids = []
    for message in db.messages:
        crc = message.get_signal_by_name("CRC")
        counter = message.get_signal_by_name("AliveCounter")
        assert (crc.start, crc.length, crc.byte_order) == (0, 8, "little_endian"), message.name
        assert (counter.start, counter.length) == (8, 4), message.name
        data_ids.append(int(message.dbc.attributes["E2EDataID"].value))
    assert 0 not in data_ids and len(set(data_ids)) == len(data_ids), data_ids


def test_every_signal_has_a_range_and_physical_signals_a_unit(db) -> None:
    for message in db.messages:
        for signal in message.signals:
            name = f"{message.name}.{signal.name}"
            assert signal.minimum is not None and signal.maximum is not None, name
            assert signal.minimum < signal.maximum, name
            raw_lo, raw_hi = (0, 2**signal.length - 1)
            if signal.is_signed:
                raw_lo, raw_hi = -(2 ** (signal.length - 1)), 2 ** (signal.length - 1) - 1
            lowest = signal.offset + signal.scale * raw_lo
            highest = signal.offset + signal.scale * raw_hi
            assert lowest - 1e-9 <= signal.minimum and signal.maximum <= highest + 1e-9, name
            if signal.scale != 1 or signal.offset != 0:
                assert signal.unit, f"{name} is scaled but has no unit"


def test_value_tables_name_modes_and_clutch_states(db) -> None:
    mode = db.get_message_by_name("ECU_Command").get_signal_by_name("DriveMode").choices
    assert [str(mode[k]) for k in range(6)] == [
        "EV", "ENGINE_START", "SPEED_SYNC", "CLUTCH_SLIP", "CLUTCH_LOCK", "HYBRID"]
    clutch = db.get_message_by_name("PLANT_Speeds").get_signal_by_name("ClutchState").choices
    assert {str(v) for v in clutch.values()} == {"UNLOCKED", "SLIPPING", "LOCKED"}


def test_lockstep_handshake_frames_carry_the_step(db) -> None:
    # The plant's speeds trigger the ECU; the ECU's command echoes that step (lockstep clock).
    speeds = db.get_message_by_name("PLANT_Speeds").get_signal_by_name("Step")
    command = db.get_message_by_name("ECU_Command").get_signal_by_name("Step")
    assert (speeds.length, speeds.scale, speeds.offset) == (command.length, 1, 0)
    assert db.get_message_by_name("ECU_Command").cycle_time == db.get_message_by_name(
        "PLANT_Speeds").cycle_time


def test_full_range_values_round_trip_through_encode_and_decode(db) -> None:
    for message in db.messages:
        for pick in (lambda s: s.minimum, lambda s: s.maximum):
            values = {s.name: pick(s) for s in message.signals}
            decoded = message.decode(message.encode(values, strict=True), decode_choices=False)
            for signal in message.signals:
                assert decoded[signal.name] == pytest.approx(values[signal.name],
                                                             abs=signal.scale / 2), signal.name


def test_the_readme_quotes_the_shipped_dbcs_hash() -> None:
    """Every DBC hash the README and its docs name is the shipped file's (a changed DBC
    changes it)."""
    root = DBC_PATH.parents[1]
    readme = "\n".join(p.read_text(encoding="utf-8")
                       for p in [root / "README.md", *sorted((root / "docs").glob("*.md"))])
    quoted = re.findall(r"DBC hash 0x([0-9A-Fa-f]{8})|hash ([0-9a-f]{8});", readme)
    assert quoted, "the README names no DBC hash"
    own = load_dbc(DBC_PATH).hash32
    assert {int(a or b, 16) for a, b in quoted} == {own}
