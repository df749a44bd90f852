"""The DBC identity check on the peer's heartbeat: it refuses, and says so once."""

from __future__ import annotations

import logging

import pytest

from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.nodes import DbcIdentity


def said(caplog: pytest.LogCaptureFixture) -> list[str]:
    lines = [record.getMessage() for record in caplog.records]
    caplog.clear()
    return lines


def test_matching_hash_is_quiet_and_allows_actuation(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    dbc = load_dbc()
    identity = DbcIdentity(dbc, "ECU_Heartbeat")
    identity.check(None)
    identity.check({"DbcHash": dbc.hash32, "ProtocolVersion": 1})
    assert not identity.mismatch and said(caplog) == []


def test_other_hash_is_one_line_naming_both_hashes_and_refuses(
        caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    dbc = load_dbc()
    identity = DbcIdentity(dbc, "ECU_Heartbeat")
    other = dbc.hash32 ^ 0x1
    identity.check({"DbcHash": other, "ProtocolVersion": 1})
    (line,) = said(caplog)
    assert identity.mismatch and "\n" not in line
    assert f"{other:08x}" in line and f"{dbc.hash32:08x}" in line
    assert "refusing to actuate" in line and str(dbc.path) in line
    identity.check({"DbcHash": other, "ProtocolVersion": 1})
    assert said(caplog) == []  # said once
    identity.check({"DbcHash": dbc.hash32, "ProtocolVersion": 1})
    assert ["confirmed" in line for line in said(caplog)] == [True]
    assert not identity.mismatch
