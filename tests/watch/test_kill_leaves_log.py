"""SIGKILL a logging `hevhil monitor --log` mid-run: every frame up to about its last second
is still in the file, for each of the three formats, read back with python-can."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import can
import pytest
from traffic import default_bus

from hevhil.canio.bus import free_udp_port
from hevhil.canio.recording import FLUSH_INTERVAL_S, read_log, sidecar_path
from hevhil.harness.supervisor import Child, module_argv
from hevhil.runtime.clock import Pacer

RATE_HZ = 1000
SEND_S = 3.0
LOSS_WINDOW_S = 1.0  # "up to about its last second"
START_TIMEOUT_S = 60.0
SEQ_ID = 0x123


def start_monitor(log: Path, port: int) -> Child:
    monitor = Child("hevhil monitor", module_argv(
        "hevhil.cli", "monitor", "-i", "udp_multicast", "--bus-kwargs", f"port={port}",
        "--once", "--duration", "600", "--log", str(log)))
    def said(line: str) -> bool:
        return "listening on" in line or "error" in line

    try:
        lines = monitor.wait_until(lambda seen: any(map(said, seen)), START_TIMEOUT_S,
                                   "listening")
    except TimeoutError:
        monitor.kill()
        raise
    line = next(filter(said, lines))
    assert "error" not in line, line
    return monitor


def send_numbered(port: int, seconds: float) -> list[tuple[int, float]]:
    """Frames 0x123 carrying a sequence number, 1 kHz on absolute deadlines; (seq, sent at)."""
    sent = []
    with default_bus(port) as bus:
        pacer = Pacer(1_000_000_000 // RATE_HZ)
        pacer.start()
        for seq in range(int(seconds * RATE_HZ)):
            pacer.wait()
            bus.send(can.Message(arbitration_id=SEQ_ID, is_extended_id=False,
                                 data=seq.to_bytes(4, "little") + b"\xa5" * 4))
            sent.append((seq, time.monotonic()))
    return sent


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_sigkill_leaves_every_frame_but_the_last_second(tmp_path: Path, suffix: str) -> None:
    log, port = tmp_path / f"killed{suffix}", free_udp_port()
    monitor = start_monitor(log, port)
    try:
        sent = send_numbered(port, SEND_S)
        monitor.signal(signal.SIGKILL)
        killed_at = time.monotonic()
        assert monitor.wait(10) == -signal.SIGKILL
    finally:
        monitor.kill()
    assert sidecar_path(log).is_file()
    seqs = [int.from_bytes(bytes(m.data[:4]), "little") for m in read_log(log)
            if m.arbitration_id == SEQ_ID]
    assert seqs == sorted(seqs) and len(seqs) == len(set(seqs))
    # every frame from the first one logged to a second before the kill is there
    must_have = {seq for seq, at in sent if at < killed_at - LOSS_WINDOW_S and seq >= seqs[0]}
    assert len(must_have) > (SEND_S - LOSS_WINDOW_S - 0.5) * RATE_HZ
    assert must_have <= set(seqs), f"{len(must_have - set(seqs))} frames lost"
    assert FLUSH_INTERVAL_S < LOSS_WINDOW_S
