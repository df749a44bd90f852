"""Processes of the checkout for the tests (on `hevhil.harness.supervisor`): a module started
with stdin empty, its output read line by line and kept, waited on by text or exit (bounded)."""

from __future__ import annotations

from os import devnull
from pathlib import Path

from hevhil.harness.supervisor import Child, module_argv

ROOT = Path(__file__).resolve().parents[2]


def bus_flags(port: int) -> list[str]:
    """The flags of a udp_multicast bus on a port of the test's own."""
    return ["-i", "udp_multicast", "--bus-kwargs", f"port={port}"]


def child(module: str, *argv: str, name: str | None = None) -> Child:
    """`python -m module argv...` from the checkout."""
    return Child(name or module, module_argv(module, *argv), cwd=ROOT, stdin_path=Path(devnull))
