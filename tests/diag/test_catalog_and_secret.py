"""The DID coding both ends share, the SecurityAccess seed/key algorithm against RFC 4231's vector,
and where the secret comes from."""

from __future__ import annotations

from pathlib import Path

import pytest

from ecu_node.diag.live import READERS
from hevhil.errors import ConfigError
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds import catalog as c
from hevhil.protocol.uds.security import BENCH_DEFAULT, ENVIRONMENT, key_for, resolve_secret


@pytest.fixture(scope="module")
def catalog() -> c.Catalog:
    return c.build_catalog(load_dbc())


def test_ids_follow_iso_15765_4() -> None:
    assert (c.PHYSICAL_REQUEST_ID, c.FUNCTIONAL_REQUEST_ID, c.RESPONSE_ID) == (0x7E0, 0x7DF,
                                                                               0x7E8)


def test_scaled_values_round_trip_and_refuse_what_their_coding_cannot_hold(catalog) -> None:
    s = catalog.by_name("sliding_surface")
    assert s.encode(-1.25) == (-1250).to_bytes(4, "big", signed=True)
    assert s.decode(s.encode(-1.25)) == pytest.approx(-1.25)
    speed = catalog.by_name("vehicle_speed")
    with pytest.raises(ValueError, match="FD11 vehicle_speed: 700 does not fit"):
        speed.encode(700)
    assert speed.encode(700, saturate=True) == b"\xff\xff"
    assert speed.encode(-3, saturate=True) == b"\x00\x00"


def test_text_is_padded_to_its_length_and_read_back_stripped(catalog) -> None:
    version = catalog.dids[0xF195]
    assert version.encode("0.1.0") == b"0.1.0" + b" " * 15
    assert version.decode(version.encode("0.1.0")) == "0.1.0"
    with pytest.raises(ValueError, match="expected 20 bytes, got 3"):
        version.decode(b"abc")


def test_case_and_mode_carry_the_dbc_value_tables(catalog) -> None:
    assert catalog.by_name("case").text(2) == "2 (III)"
    assert catalog.by_name("mode").text(3) == "3 (CLUTCH_SLIP)"
    assert catalog.by_name("mode").length == 1


def test_dids_are_found_by_name_or_hex_and_an_unknown_one_lists_them(catalog) -> None:
    assert catalog.parse("mode").number == catalog.parse("FD02").number == \
        catalog.parse("0xfd02").number == 0xFD02
    with pytest.raises(ConfigError, match="unknown DID 'speed' .*F195 software_version"):
        catalog.parse("speed")


def test_every_live_did_has_a_value_the_loop_publishes(catalog) -> None:
    static = {"active_session", "ecu_serial", "software_version", "dbc_hash"}
    live = {d.name for d in catalog.dids.values() if d.live and not d.writable} - static
    assert live == set(READERS)


def test_the_key_is_the_first_four_bytes_of_hmac_sha256() -> None:
    # RFC 4231, test case 1
    assert key_for(b"\x0b" * 20, b"Hi There") == bytes.fromhex("b0344c61")


def test_the_secret_comes_from_the_file_then_the_environment_then_the_default(
        tmp_path: Path) -> None:
    path = tmp_path / "secret"
    path.write_bytes(b"from the file\n")
    assert resolve_secret(path, {ENVIRONMENT: "env"}).value == b"from the file"
    from_env = resolve_secret(None, {ENVIRONMENT: "from the environment"})
    assert (from_env.value, from_env.insecure) == (b"from the environment", False)
    default = resolve_secret(None, {})
    assert default.value == BENCH_DEFAULT and default.insecure
    assert "INSECURE" in default.describe() and "\n" not in default.describe()


@pytest.mark.parametrize("content, message", [(None, "cannot read"), (b"\n", "is empty")])
def test_a_bad_secret_file_is_one_line_naming_it(tmp_path: Path, content: bytes | None,
                                                 message: str) -> None:
    path = tmp_path / "secret"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ConfigError, match=f"--uds-secret-file {path}: .*{message}"):
        resolve_secret(path, {})
