"""The dashboard and lockstep runs as real processes (`hevhil.harness.supervisor.Child`) on a
udp_multicast port of the test's own, and requests to the dashboard's HTTP API; every wait is
bounded and on an event (a line of output, a frame, an answer), never a sleep."""

from __future__ import annotations

import json
import re
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from support.procs import bus_flags, child

from hevhil.harness.supervisor import Child

URL = re.compile(r"serving (http://\S+)")
STOP_S = 15.0
START_S = 120.0  # a lockstep run's start and first 15 s on a loaded 2-core host
SECRET = b"the dashboard tests' own UDS secret"
# case III's clutch slips at 13.4-14.0 s, and the ECU refuses a write while it slips (NRC 0x22)
PAST_THE_SLIP = "plant: t=15 s"


def request(url: str, body: dict | None = None, token: str | None = None) -> tuple[int, dict]:
    """(HTTP status, JSON answer) of a GET, or of a POST of `body`, with the token if given."""
    headers = {"Content-Type": "application/json"}
    if token is not None:
        headers["Authorization"] = f"token {token}"
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers=headers,
                                 method="GET" if body is None else "POST")
    try:
        with urllib.request.urlopen(req, timeout=30) as answer:
            return answer.status, json.loads(answer.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def secret_file(folder: Path, secret: bytes = SECRET) -> Path:
    """A --uds-secret-file holding `secret`."""
    path = folder / "uds-secret"
    path.write_bytes(secret + b"\n")
    return path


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
def lockstep_run(port: int, case: str, duration_s: float, *extra: str) -> Iterator[Child]:
    """`hevhil run --clock lockstep` on bus port `port` (and `extra` flags), stopped at the end
    if still running."""
    run = child("hevhil.cli", "run", "--clock", "lockstep", "--case", case, "--duration",
                f"{duration_s:g}", *bus_flags(port), *extra, name="hevhil run")
    try:
        yield run
    finally:
        run.stop(STOP_S)


@contextmanager
def calibratable_run(port: int, secret: Path) -> Iterator[Child]:
    """A lockstep case III run whose ECU holds the secret in `secret`, from the moment it is
    past its clutch engagement (so no write meets a slipping clutch) until the test ends."""
    with lockstep_run(port, "III", 600, "--uds-secret-file", str(secret)) as run:
        run.wait_for(PAST_THE_SLIP, START_S)
        yield run
