"""The monitor keeps up with the full DBC traffic (~1.5 kHz) from another process on a real
udp_multicast bus, redrawing as it goes: it counts as many frames as a bare python-can
receive loop in a third process does (on a loaded host the kernel drops datagrams for both;
that is the baseline, not a fixed count), and leaves nothing queued."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import can
from traffic import default_bus

from hevhil.canio.bus import free_udp_port
from hevhil.canio.inbox import Inbox
from hevhil.harness.supervisor import Child
from hevhil.protocol.dbc import load_dbc
from hevhil.tools.monitor import follow, render
from hevhil.tools.monitor.state import MonitorState

TRAFFIC = Path(__file__).with_name("traffic.py")
SEND_S = 3.0


def test_every_frame_of_a_full_rate_sender_is_counted() -> None:
    port, dbc = free_udp_port(), load_dbc()
    redraws = []
    with default_bus(port) as bus:
        inbox = Inbox()
        notifier = can.Notifier(bus, [inbox], timeout=0.1)
        state = MonitorState(dbc, time.time_ns(), bus_description="test")
        baseline = Child("bare receiver", [sys.executable, str(TRAFFIC), "count", str(port)])
        sender = None
        try:
            baseline.wait_for("ready", 60)
            sender = Child("sender", [sys.executable, str(TRAFFIC), str(port), str(SEND_S)])
            while sender.poll() is None:   # bounded by the sender's own run
                follow(state, inbox, 0.5, lambda: redraws.append(render(state)))
            follow(state, inbox, 0.5)      # what was still in flight
            assert sender.wait(30) == 0 and baseline.wait(60) == 0
            sent, bare = int(sender.lines[-1]), int(baseline.lines[-1])
        finally:
            for child in (baseline, sender):
                if child is not None:
                    child.kill()
            notifier.stop()
    assert inbox.get(0) is None                    # the queue was drained
    assert len(redraws) >= 10                      # it redrew while the frames came
    assert sent >= SEND_S * 1000
    assert state.frames >= bare - 0.002 * sent, \
        f"monitor {state.frames}, bare receiver {bare}, sent {sent}"
    assert state.frames <= sent
