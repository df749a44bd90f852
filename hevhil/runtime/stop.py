"""SIGTERM and SIGINT as a request to stop, taken by a node's loop at a step boundary.

The handler `install()` sets only notes the signal. The loop calls `check()` once a step, and
its bounded waits at least every WAIT_SLICE_S, which raises `Stopped` there: the run ends on
a whole step, so its summary (steps, wall time, lateness, the trace) is consistent, and the
bus and the log are closed on the way out. A second signal before the loop looked stops at
once (a loop that does not look is stuck; Ctrl-C twice still gets out).

`Stopped.status` is the exit status of a process stopped by a signal: 128 + its number (130
for SIGINT, 143 for SIGTERM), as a shell reports it.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from types import FrameType

SIGNALS = (signal.SIGTERM, signal.SIGINT)
WAIT_SLICE_S = 0.1  # a bounded wait looks at the request at least this often


class Stopped(Exception):
    """SIGTERM or SIGINT: finish cleanly (close the bus, write the summary)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def status(self) -> int:
        return 128 + self.signum


class StopRequest:
    """The signal that asked this process to stop, if one did."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def check(self) -> None:
        """Raise Stopped if a signal asked for it."""
        if self.signum is not None:
            raise Stopped(self.signum)

    def handle(self, signum: int, _frame: FrameType | None) -> None:
        if self.signum is not None:
            raise Stopped(signum)  # a second signal: the loop did not look, stop now
        self.signum = signum


_REQUEST = StopRequest()


def request() -> StopRequest:
    """This process's stop request (never signalled unless `install()` ran)."""
    return _REQUEST


def install() -> StopRequest:
    """Take SIGTERM and SIGINT as stop requests from now on (main thread only)."""
    _REQUEST.signum = None
    for signum in SIGNALS:
        signal.signal(signum, _REQUEST.handle)
    return _REQUEST


@contextlib.contextmanager
def taken() -> Iterator[StopRequest]:
    """`install()` for the time of a `with`, the previous handlers back after it (a node or a
    run called in a test's process leaves the test's Ctrl-C as it was)."""
    previous = {signum: signal.getsignal(signum) for signum in SIGNALS}
    try:
        yield install()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
