"""Received frames with their arrival time, two ways with one interface (`get`, `drain`,
`errors`).

- `Inbox`: a python-can Listener that only queues frames; a Notifier's thread fills it and the
  tool's loop drains it at its own pace (as `cantools monitor` does). The monitor and the
  injector use it: they must not miss frames while they render or send.
- `BusReader`: the node loops read the bus themselves, so a frame goes from the socket to the
  controller with no thread wake-up or GIL hand-off (in lockstep 10-40 % more steps/s, and
  half the ECU's response time: p50 about 210 us against 360 us on the development machine).

Either way a reception error (a junk datagram on udp_multicast, a driver hiccup) is counted and
reading goes on, so one bad frame cannot stop reception.
"""

from __future__ import annotations

import queue
import time
from collections import Counter

import can

from hevhil.canio.own_frames import OwnFrames

ERROR_BACKOFF_S = 0.001  # s, between reads of a socket that keeps failing


def is_junk(exc: Exception) -> bool:
    """A datagram python-can could not unpack, rather than a socket that failed.

    python-can wraps both in CanOperationError; an unpacking error is the cause of the first,
    an OSError (or nothing) of the second."""
    cause = exc.__cause__
    return (isinstance(exc, can.CanOperationError) and cause is not None
            and not isinstance(cause, OSError))


def count_error(errors: Counter[str], exc: Exception) -> str:
    """Book a reception error as junk or bus_error; its one-line description."""
    errors["junk" if is_junk(exc) else "bus_error"] += 1
    return f"{type(exc).__name__}: {exc}"


class Inbox(can.Listener):
    """Frames received by a Notifier, each stamped with `time.monotonic_ns()` on arrival."""

    def __init__(self) -> None:
        self.frames: queue.SimpleQueue[tuple[int, can.Message]] = queue.SimpleQueue()
        self.errors: Counter[str] = Counter()
        self.last_error: str = ""

    def on_message_received(self, msg: can.Message) -> None:
        self.frames.put((time.monotonic_ns(), msg))

    def on_error(self, exc: Exception) -> None:
        self.last_error = count_error(self.errors, exc)

    def get(self, timeout_s: float | None) -> tuple[int, can.Message] | None:
        """The next (arrival ns, frame), waiting up to `timeout_s` (0: don't wait)."""
        try:
            if timeout_s is not None and timeout_s <= 0:
                return self.frames.get_nowait()
            return self.frames.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def drain(self) -> list[tuple[int, can.Message]]:
        """Everything queued so far, oldest first."""
        items = []
        while (item := self.get(0)) is not None:
            items.append(item)
        return items


class BusReader:
    """The Inbox's `get` / `drain` / `errors`, read from the bus in the caller's own thread.

    A node's loop uses this: no reader thread and no queue between a frame's arrival and its
    use, so no thread wake-up and GIL hand-off per frame, and the reader can never run at
    another priority than the loop. `listeners` (a Recorder) see each frame as it is read.
    A reception error is counted and reading goes on, as with the Inbox. A frame on one of
    `own`'s IDs (only this node sends them) is handed to it, not returned: its own copy is
    dropped, another node's raises ForeignBench (`hevhil.canio.own_frames`).
    """

    def __init__(self, bus: can.BusABC, listeners: list[can.Listener] | None = None,
                 own: OwnFrames | None = None) -> None:
        self.bus = bus
        self.listeners = listeners or []
        self.own = own
        self.errors: Counter[str] = Counter()
        self.last_error: str = ""

    def get(self, timeout_s: float | None) -> tuple[int, can.Message] | None:
        """The next (read ns, frame), waiting up to `timeout_s` (0: don't wait)."""
        deadline = None if timeout_s is None else time.monotonic() + max(timeout_s, 0.0)
        while True:
            remaining = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            try:
                msg = self.bus.recv(remaining)
            except can.CanError as exc:
                self.last_error = count_error(self.errors, exc)
                if not is_junk(exc):  # a failing socket may fail at once: don't spin on it
                    time.sleep(min(ERROR_BACKOFF_S, remaining or ERROR_BACKOFF_S))
                if deadline is not None and time.monotonic() >= deadline:
                    return None
                continue
            if msg is None:
                return None
            if self.own is not None and msg.arbitration_id in self.own.ids:
                self.own.heard(msg)
                continue
            for listener in self.listeners:
                listener.on_message_received(msg)
            return time.monotonic_ns(), msg

    def drain(self) -> list[tuple[int, can.Message]]:
        """Everything the socket holds now, oldest first."""
        items = []
        while (item := self.get(0)) is not None:
            items.append(item)
        return items
