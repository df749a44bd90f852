"""Node processes for the fault tests (`support.procs`): started on a private udp_multicast
port in realtime, each writing its summary, read back at the end."""

from __future__ import annotations

import json
from pathlib import Path

from support.procs import bus_flags, child

from hevhil.harness.supervisor import Child
from hevhil.runtime.node_cli import EXIT_OK, EXIT_SAFE_STATE

# A realtime node on a loaded host can miss 3 cycles in a row in its last steps and then
# rightly ends in its safe state (status 3): the fault tests check what they check elsewhere.
ENDED = (EXIT_OK, EXIT_SAFE_STATE)


def node(module: str, port: int, summary: Path, *extra: str) -> Child:
    return child(module, *bus_flags(port), "--clock", "realtime", "--summary", str(summary),
                 *extra)


def read(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))
