"""The dashboard and lockstep runs as real processes (`hevhil.harness.supervisor.Child`) on a
udp_multicast port of the test's own; every wait is bounded and on an event (a line of output,
a frame), never a sleep."""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager

from support.procs import bus_flags, child

from hevhil.harness.supervisor import Child

URL = re.compile(r"serving (http://\S+)")
STOP_S = 15.0


@contextmanager
def dashboard(port: int, *extra: str) -> Iterator[tuple[str, Child]]:
    """`hevhil dashboard` on bus port `port` and any free TCP port: (url, its process)."""
    dash = child("hevhil.cli", "dashboard", "--port", "0", *bus_flags(port), *extra,
                 name="hevhil dashboard")
    try:
        match = URL.search(dash.wait_for("serving http", 60))
        assert match is not None
        yield match.group(1), dash
    finally:
        dash.stop(STOP_S)


@contextmanager
def lockstep_run(port: int, case: str, duration_s: float) -> Iterator[Child]:
    """`hevhil run --clock lockstep` on bus port `port`, stopped at the end if still running."""
    run = child("hevhil.cli", "run", "--clock", "lockstep", "--case", case, "--duration",
                f"{duration_s:g}", *bus_flags(port), name="hevhil run")
    try:
        yield run
    finally:
        run.stop(STOP_S)
