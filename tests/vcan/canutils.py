"""Drive can-utils (candump, cansend) from tests on a real SocketCAN channel.

Helpers shared by every vcan test: open a python-can socketcan bus, start `candump -L` and wait
until its socket is really listening, send frames with `cansend`, and turn `candump -L` lines
into `can.Message` objects. Every wait is bounded; nothing sleeps.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import subprocess
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import can
import pytest

from hevhil.harness.supervisor import Child

VCAN_CHANNEL = "vcan0"
# af_can lists each receiving socket's filters here, one file per kind of filter.
_RCVLISTS = Path("/proc/net/can")


def open_bus(channel: str = VCAN_CHANNEL, **kwargs: object) -> can.BusABC:
    """A python-can socketcan bus on `channel` (extra kwargs go to python-can)."""
    return can.Bus(interface="socketcan", channel=channel, **kwargs)


def vcan_problem(channel: str = VCAN_CHANNEL) -> str | None:
    """Why `channel` cannot be used as a SocketCAN bus here, or None when it can."""
    if not Path("/sys/class/net", channel).exists():
        return f"no network device {channel}"
    try:
        open_bus(channel).shutdown()
    except (OSError, can.CanError) as exc:
        return f"python-can socketcan cannot open {channel}: {exc}"
    return None


def missing_can_utils() -> list[str]:
    """The can-utils programs these helpers need that are not on PATH."""
    return [tool for tool in ("candump", "cansend") if shutil.which(tool) is None]


def format_frame(msg: can.Message) -> str:
    """`msg` in the cansend / candump -L notation: 123#DEADBEEF, 12345678#01, 123#R."""
    can_id = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    if msg.is_remote_frame:
        return f"{can_id}#R"
    return f"{can_id}#{bytes(msg.data).hex().upper()}"


def cansend(frame: str | can.Message, channel: str = VCAN_CHANNEL, timeout: float = 10.0) -> None:
    """Send one frame with can-utils' cansend; raises CalledProcessError if cansend refuses it."""
    text = frame if isinstance(frame, str) else format_frame(frame)
    subprocess.run(
        ["cansend", channel, text], check=True, timeout=timeout, capture_output=True, text=True
    )


def parse_candump_log(lines: str | Iterable[str]) -> list[can.Message]:
    """Parse `candump -L` lines, e.g. `(1700000000.000001) vcan0 0A0#0102`, into messages.

    python-can's own reader of this format is used, so timestamps, extended IDs, RTR and error
    frames come out as python-can represents them everywhere else.
    """
    text = lines if isinstance(lines, str) else "\n".join(line.rstrip("\n") for line in lines)
    return list(can.CanutilsLogReader(io.StringIO(text)))


def _listeners(channel: str) -> int:
    """How many receive filters the kernel holds for `channel` (a socket has one or more)."""
    return sum(
        1
        for rcvlist in _RCVLISTS.glob("rcvlist_*")
        for line in rcvlist.read_text().splitlines()
        if line.split()[:1] == [channel]
    )


class Candump:
    """`candump -L <channel> [filters]` in the background (a `hevhil.harness.supervisor.Child`);
    use as a context manager.

    `log_format=False` keeps candump's default line layout instead of -L; `options` are extra
    candump flags (e.g. `-D`: keep running while the interface is down).

    `start()` returns only once the kernel lists candump's socket as a receiver, so no frame sent
    afterwards can be missed. `wait_for(n)` blocks (bounded) until n frames have arrived.
    Waiting on the receiver count assumes no other socket on the channel is opened or closed
    during start(), which holds within one test.
    """

    def __init__(self, channel: str = VCAN_CHANNEL, filters: Iterable[str] = (), *,
                 log_format: bool = True, options: Iterable[str] = ()) -> None:
        self.channel = channel
        filters = list(filters)
        self.args = ["candump", *options, *(["-L"] if log_format else []),
                     ",".join([channel, *filters]) if filters else channel]
        self._child: Child | None = None

    @property
    def lines(self) -> list[str]:
        return [] if self._child is None else self._child.lines

    def start(self, timeout: float = 10.0) -> Candump:
        before = _listeners(self.channel)
        # stdbuf: candump writes to a pipe, which libc would otherwise buffer in 4 KiB blocks.
        self._child = child = Child("candump", ["stdbuf", "-oL", *self.args])
        deadline = time.monotonic() + timeout
        while _listeners(self.channel) <= before:
            if child.poll() is not None:
                raise RuntimeError(f"{' '.join(self.args)} exited: {child.tail(5)}")
            if time.monotonic() > deadline:
                self.stop()
                raise TimeoutError(f"{' '.join(self.args)} not listening after {timeout} s")
            with contextlib.suppress(TimeoutError):  # poll the kernel's list every 10 ms
                child.wait_until(lambda lines: child.poll() is not None, 0.01, "exit")
        return self

    @property
    def frames(self) -> list[can.Message]:
        """Everything captured so far, parsed."""
        return parse_candump_log(list(self.lines))

    def wait_for(self, count: int, timeout: float = 10.0) -> list[can.Message]:
        """Block until at least `count` frames were captured; raise TimeoutError after `timeout`."""
        assert self._child is not None
        lines = self._child.wait_until(lambda seen: len(seen) >= count, timeout,
                                       f"{count} frames")
        return parse_candump_log(lines)

    def wait_until(self, predicate: Callable[[list[str]], bool], timeout: float,
                   what: str) -> list[str]:
        """Block until `predicate(lines)` holds (checked on every new line); TimeoutError naming
        `what` after `timeout`. It sees the whole list each time (it may keep a cursor)."""
        assert self._child is not None
        return self._child.wait_until(predicate, timeout, what)

    def stop(self, timeout: float = 10.0) -> list[str]:
        """Stop candump and return every line it printed."""
        if self._child is not None:
            self._child.stop(grace_s=timeout)
        return list(self.lines)

    def __enter__(self) -> Candump:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


SKIP_REASON = "needs SocketCAN vcan0: run .ci/vcan-vm (this kernel has no CAN)"


def vcan_unavailable() -> str | None:
    """Why the vcan tests cannot run here, or None when they can."""
    if not Path("/sys/class/net", VCAN_CHANNEL).exists():
        return SKIP_REASON
    problem = vcan_problem(VCAN_CHANNEL)
    if problem is not None:
        return f"{SKIP_REASON}; here: {problem}"
    tools = missing_can_utils()
    if tools:
        return f"needs can-utils ({', '.join(tools)}): apt-get install can-utils"
    return None


UNAVAILABLE = vcan_unavailable()
# Every vcan test module carries this: skipped, with the reason, where vcan0 cannot be used.
requires_vcan = pytest.mark.skipif(UNAVAILABLE is not None, reason=str(UNAVAILABLE))
