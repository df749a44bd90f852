"""Node processes for the fault tests (on `hevhil.harness.supervisor`): started on a private
udp_multicast port, their output read line by line, waited on by text or exit (bounded),
killed at the end."""

from __future__ import annotations

import json
from pathlib import Path

from hevhil.harness.supervisor import Child, module_argv

ROOT = Path(__file__).resolve().parents[2]


def proc(module: str, *argv: str) -> Child:
    """`python -m module argv...` from the checkout, its output merged and kept."""
    return Child(module, module_argv(module, *argv), cwd=ROOT)


def bus_args(port: int) -> list[str]:
    return ["-i", "udp_multicast", "--bus-kwargs", f"port={port}"]


def node(module: str, port: int, summary: Path, *extra: str) -> Child:
    return proc(module, *bus_args(port), "--clock", "realtime", "--summary", str(summary),
                *extra)


def read(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))
