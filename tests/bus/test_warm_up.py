"""The real-time warm-up: first calls on scratch codecs, the start-up heap frozen, the switch."""

from __future__ import annotations

import ctypes
import ctypes.util
import gc

import pytest

from hevhil.protocol.dbc import load_dbc
from hevhil.runtime import warm_up


@pytest.fixture
def restored():
    """The test process as it was: its heap back to the collector, its memory unlocked."""
    yield
    gc.unfreeze()
    ctypes.CDLL(ctypes.util.find_library("c")).munlockall()


def test_first_calls_give_the_received_messages_decoded_and_touch_no_node_codec() -> None:
    dbc = load_dbc(None)
    seen = warm_up.codec_first_calls(dbc, "ECU")
    received = {s.name for m in dbc.received_by("ECU") for s in m.signals}
    assert received <= set(seen)  # every signal the ECU receives, decoded from the zeros


def test_prepare_runs_the_first_calls_then_freezes_the_heap(restored) -> None:
    calls = []
    line = warm_up.prepare(lambda: calls.append("first"))
    assert calls == ["first"] and gc.get_freeze_count() > 0
    assert line.startswith("warm-up done, ") and "start-up objects frozen; memory " in line


def test_the_switch_skips_it_and_says_so(monkeypatch, restored) -> None:
    monkeypatch.setenv("HEVHIL_WARM_UP", "0")
    calls = []
    assert warm_up.prepare(lambda: calls.append("first")) == "warm-up skipped (HEVHIL_WARM_UP=0)"
    assert calls == []


def test_memory_locking_says_what_it_got(restored) -> None:
    assert warm_up.lock_memory().startswith(("memory locked", "memory not locked ("))


def test_the_ipc_lock_capability_is_read_from_the_process_status(tmp_path) -> None:
    status = tmp_path / "status"
    status.write_text("Name:\tx\nCapEff:\t0000000000004000\n")  # bit 14 alone
    assert warm_up.has_ipc_lock(status)
    status.write_text("Name:\tx\nCapEff:\t0000000000003fff\n")
    assert not warm_up.has_ipc_lock(status)
    assert not warm_up.has_ipc_lock(tmp_path / "missing")


def test_a_limited_process_is_left_unlocked_and_says_why(monkeypatch) -> None:
    monkeypatch.setattr(warm_up.resource, "getrlimit", lambda which: (8 << 20, 8 << 20))
    monkeypatch.setattr(warm_up, "has_ipc_lock", lambda: False)
    assert warm_up.lock_memory() == \
        "memory not locked (RLIMIT_MEMLOCK 8192 KiB, no CAP_IPC_LOCK)"
