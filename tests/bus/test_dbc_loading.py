"""load_dbc: the facts the nodes read from the DBC, and one clear line when it does not fit."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from hevhil.errors import DbcError
from hevhil.protocol.dbc import load_dbc

DBC_PATH = Path(__file__).resolve().parents[2] / "dbc" / "hev_powertrain.dbc"
LOOP_MESSAGES = ("ECU_Command", "PLANT_Speeds")


def test_cycle_times_data_ids_and_roles_come_from_the_dbc() -> None:
    dbc = load_dbc(DBC_PATH)
    assert dbc.cycle_ms["PLANT_Status"] == 100 and dbc.cycle_ms["ECU_Heartbeat"] == 1000
    assert dbc.data_id["ECU_Command"] == 16 and dbc.data_id["PLANT_Speeds"] == 33
    assert {m.name for m in dbc.sent_by("ECU")} == {"ECU_Command", "ECU_Status",
                                                    "ECU_Heartbeat"}
    plant_sends = {m.name for m in dbc.sent_by("PLANT")}
    assert {m.name for m in dbc.received_by("ECU")} == plant_sends
    assert {m.name for m in dbc.received_by("PLANT")} == {m.name for m in dbc.sent_by("ECU")}


def test_hash_is_the_first_32_bits_of_the_sha256_of_the_file() -> None:
    digest = hashlib.sha256(DBC_PATH.read_bytes()).digest()
    assert load_dbc(DBC_PATH).hash32 == int.from_bytes(digest[:4], "big")


def test_hash_changes_with_one_byte(tmp_path: Path) -> None:
    copy = tmp_path / "copy.dbc"
    copy.write_bytes(DBC_PATH.read_bytes() + b"\n")
    assert load_dbc(copy).hash32 != load_dbc(DBC_PATH).hash32


def test_control_loop_closes_every_1_to_2_ms() -> None:
    dbc = load_dbc(DBC_PATH)
    for name in LOOP_MESSAGES:
        assert 1 <= dbc.cycle_ms[name] <= 2, name


def test_missing_file_is_one_line_naming_it(tmp_path: Path) -> None:
    with pytest.raises(DbcError, match="nothere.dbc: cannot read DBC") as caught:
        load_dbc(tmp_path / "nothere.dbc")
    assert "\n" not in str(caught.value)


def test_missing_attribute_names_file_message_and_attribute(tmp_path: Path) -> None:
    broken = tmp_path / "broken.dbc"
    text = DBC_PATH.read_text(encoding="utf-8")
    broken.write_text(text.replace('BA_ "E2EDataID" BO_ 177 33;\n', ""), encoding="utf-8")
    with pytest.raises(DbcError, match=r'broken.dbc: message "PLANT_Speeds": missing the '
                                       r'attribute "E2EDataID"'):
        load_dbc(broken)


def test_missing_e2e_signal_is_named(tmp_path: Path) -> None:
    broken = tmp_path / "nocrc.dbc"
    text = DBC_PATH.read_text(encoding="utf-8")
    start = text.index("BO_ 768 PLANT_Status")
    line = text.index(' SG_ CRC', start)
    end = text.index("\n", line) + 1
    broken.write_text(text[:line] + text[end:], encoding="utf-8")
    with pytest.raises(DbcError, match='message "PLANT_Status": missing the E2E signal "CRC"'):
        load_dbc(broken)


def test_garbage_file_is_not_a_valid_dbc(tmp_path: Path) -> None:
    junk = tmp_path / "junk.dbc"
    junk.write_text("BO_ this is not a dbc\n", encoding="utf-8")
    with pytest.raises(DbcError, match="junk.dbc: not a valid DBC") as caught:
        load_dbc(junk)
    assert "\n" not in str(caught.value)


def test_unknown_node_lists_the_valid_ones() -> None:
    with pytest.raises(DbcError, match=r"unknown node 'GATEWAY' \(expected one of PLANT, ECU\)"):
        load_dbc(DBC_PATH).sent_by("GATEWAY")


def test_unknown_message_lists_the_valid_ones() -> None:
    with pytest.raises(DbcError, match='no message "ECU_Cmd".*ECU_Command'):
        load_dbc(DBC_PATH).message("ECU_Cmd")


def test_the_protocol_version_is_the_number_ending_the_dbc_version() -> None:
    assert load_dbc(DBC_PATH).protocol_version == 1  # VERSION "hevhil 1"


def test_a_version_without_a_number_is_refused(tmp_path: Path) -> None:
    broken = tmp_path / "noversion.dbc"
    broken.write_text(DBC_PATH.read_text(encoding="utf-8").replace(
        'VERSION "hevhil 1"', 'VERSION "hevhil"'), encoding="utf-8")
    with pytest.raises(DbcError, match='VERSION "hevhil": expected a name and a number'):
        load_dbc(broken)


def _with_table_line(tmp_path: Path, old: str, new: str) -> Path:
    """The shipped DBC with one value-table line changed (the VAL_ of the signal and its table)."""
    text = DBC_PATH.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "tables.dbc"
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path


@pytest.mark.parametrize(("old", "new", "said"), [
    ('2 "LOCKED" 1 "SLIPPING"', '1 "LOCKED" 2 "SLIPPING"',
     'signal "ClutchState": value table 0 "UNLOCKED" 1 "LOCKED" 2 "SLIPPING", but '
     'hevhil.protocol.tables.ClutchState is 0 "UNLOCKED" 1 "SLIPPING" 2 "LOCKED"'),
    ('5 "HYBRID" 4 "CLUTCH_LOCK"', '5 "HYBRID" 4 "LOCK_BLEND"',
     'signal "DriveMode": value table 0 "EV" 1 "ENGINE_START" 2 "SPEED_SYNC" 3 "CLUTCH_SLIP" '
     '4 "LOCK_BLEND" 5 "HYBRID" 6 "SAFE", but hevhil.protocol.tables.DriveMode is'),
])
def test_a_value_table_the_code_switches_on_must_be_the_dbcs(tmp_path: Path, old: str, new: str,
                                                             said: str) -> None:
    path = _with_table_line(tmp_path, old, new)
    with pytest.raises(DbcError) as caught:
        load_dbc(path)
    assert str(caught.value).startswith(f"{path}: {said}") and "\n" not in str(caught.value)


def test_a_reserved_code_beyond_the_signals_range_is_no_value() -> None:
    dbc = load_dbc(DBC_PATH)
    assert "RESERVED" in dbc.enum("DriveMode").__members__
    assert "RESERVED" not in dbc.labels("DriveMode") and "RESERVED" not in dbc.cases
