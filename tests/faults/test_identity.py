"""The DBC identity check on the peer's heartbeat: it refuses, and tells it once (an event)."""

from __future__ import annotations

import logging

import pytest

from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.events import Kind
from hevhil.runtime.nodes import DbcIdentity, node_events


def identity_of(dbc):  # type: ignore[no-untyped-def]
    events, kept = node_events("PLANT")
    return DbcIdentity(dbc, "ECU_Heartbeat", events), kept


def said(caplog: pytest.LogCaptureFixture) -> list[str]:
    lines = [record.getMessage() for record in caplog.records]
    caplog.clear()
    return lines


def test_matching_hash_is_one_line_and_allows_actuation(
        caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    dbc = load_dbc()
    identity, kept = identity_of(dbc)
    identity.check(None)
    identity.check({"DbcHash": dbc.hash32, "ProtocolVersion": 1})
    identity.check({"DbcHash": dbc.hash32, "ProtocolVersion": 1})
    (line,) = said(caplog)
    assert not identity.mismatch and line.endswith(f"DbcHash {dbc.hash32:08x} is ours: the same "
                                                   "DBC")
    assert [e.kind for e in kept.events] == [Kind.DBC_CONFIRMED]


def test_other_hash_is_one_line_naming_both_hashes_and_refuses(
        caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO)
    dbc = load_dbc()
    identity, kept = identity_of(dbc)
    other = dbc.hash32 ^ 0x1
    identity.check({"DbcHash": other, "ProtocolVersion": 1})
    (line,) = said(caplog)
    assert identity.mismatch and "\n" not in line
    assert f"{other:08x}" in line and f"{dbc.hash32:08x}" in line
    assert "refusing to actuate" in line and str(dbc.path) in line
    identity.check({"DbcHash": other, "ProtocolVersion": 1})
    assert said(caplog) == []  # said once
    identity.check({"DbcHash": dbc.hash32, "ProtocolVersion": 1})
    assert ["is ours" in line for line in said(caplog)] == [True]
    assert not identity.mismatch
    mismatch, confirmed = kept.events
    assert mismatch.kind is Kind.DBC_MISMATCH and mismatch.failed is True
    assert mismatch.conditions == confirmed.conditions == ("dbc_mismatch",)
    assert confirmed.failed is False
