"""Diagnostics on the console: `logging`, one line per record, in the form `PROG: message`.

Every process of hevhil (the two nodes, the `hevhil` commands, the benchmarks) calls
`setup(prog, verbosity)` once its flags are parsed, never at import. Records go to stderr,
which stdout leaves free for data (--json, dump lines). An error reads `PROG: error: ...`, as
argparse's own do (`hevhil: error: ...` for every `hevhil` command, whose other lines name the
command: `hevhil run: ...`). `-v` shows debug records, `-q`/`--quiet` only warnings and errors;
other libraries' records (python-can, asyncio, distributed) show from warnings up.
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import TextIO

OWN_LOGGERS = ("hevhil", "plant_node", "ecu_node", "benchmarks")


class _Stderr(logging.StreamHandler):  # type: ignore[type-arg]
    """A handler on whatever sys.stderr is when a record comes (pytest swaps it per test)."""

    @property
    def stream(self) -> TextIO:
        return sys.stderr

    @stream.setter
    def stream(self, _value: TextIO) -> None:
        pass  # StreamHandler.__init__ sets it; the property always answers sys.stderr


class LineFormatter(logging.Formatter):
    """`PROG: message`; `ERROR_PROG: error: message` for errors."""

    def __init__(self, prog: str, error_prog: str | None = None) -> None:
        super().__init__()
        self.prog, self.error_prog = prog, error_prog or prog

    def format(self, record: logging.LogRecord) -> str:
        if record.levelno >= logging.ERROR:
            return f"{self.error_prog}: error: {record.getMessage()}"
        return f"{self.prog}: {record.getMessage()}"


_handler: logging.Handler | None = None


def setup(prog: str, verbosity: int = 0, error_prog: str | None = None) -> None:
    """Route diagnostics to stderr as `prog: ...` (errors as `error_prog: error: ...`);
    verbosity -1 quiet, 0 normal, 1 debug."""
    global _handler
    root = logging.getLogger()
    if _handler is not None:
        root.removeHandler(_handler)
    _handler = _Stderr()
    _handler.setFormatter(LineFormatter(prog, error_prog))
    root.addHandler(_handler)
    root.setLevel(logging.WARNING)
    level = logging.DEBUG if verbosity > 0 else logging.WARNING if verbosity < 0 else logging.INFO
    for name in OWN_LOGGERS:
        logging.getLogger(name).setLevel(level)


def plural(count: int, word: str, many: str | None = None) -> str:
    """'1 step', '2 steps' ('many' for an irregular plural)."""
    return f"{count} {word if count == 1 else many or word + 's'}"


def add_verbosity_arguments(parser: argparse.ArgumentParser) -> None:
    """-v / --verbose and -q / --quiet, the same on every command."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-v", "--verbose", dest="verbosity", action="store_const", const=1,
                       default=argparse.SUPPRESS, help="show debug diagnostics too")
    group.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=-1,
                       default=argparse.SUPPRESS, help="show only warnings and errors")


def verbosity(args: argparse.Namespace) -> int:
    return int(getattr(args, "verbosity", 0))
