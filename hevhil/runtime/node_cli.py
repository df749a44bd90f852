"""The command line both node processes share: their flags, and how a node's run ends.

`node_flags()` is the parent parser of the flags of a run (python-can's bus flags from
`hevhil.canio.bus`, then --clock, --case, --config, --dbc, --duration, --peer-timeout, --rejoin,
--faults, and -v/--quiet, --debug). `python -m plant_node`, `python -m ecu_node` and
`hevhil run` all take it, so a flag added here reaches both nodes with no second copy.
`node_parser` adds what belongs to one process (--summary, --log).

`main_guard` parses, sets up the console (`hevhil.console`) and turns errors into one line
and an exit status: a HevhilError at start-up is status 2, a peer lost mid-run 1, SIGTERM or
Ctrl-C 130 (SIGTERM stops a node like Ctrl-C, so it still writes its summary).
"""

from __future__ import annotations

import argparse
import logging
import signal
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from types import FrameType
from typing import NoReturn

from hevhil import console
from hevhil.canio import bus as hbus
from hevhil.canio.recording import add_log_argument
from hevhil.config.paths import default_config_dir
from hevhil.errors import BusError, DbcError, HevhilError
from hevhil.protocol.dbc import load_dbc

CLOCKS = ("realtime", "lockstep")
DEFAULT_CASE = "III"
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

log = logging.getLogger(__name__)


class PeerLost(BusError):
    """The other node went silent mid-run (exit status 1, not a usage error)."""


class Stopped(Exception):
    """SIGTERM or Ctrl-C: finish cleanly (close the bus, write the summary)."""


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line (what and where) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see --help)\n")


def seconds(text: str) -> float:
    """An argparse type: a time in seconds, more than zero."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected seconds > 0, got {text}")
    return value


def console_flags() -> argparse.ArgumentParser:
    """-v/--quiet and --debug: the flags every hevhil process takes (a parent parser)."""
    parser = argparse.ArgumentParser(add_help=False)
    console.add_verbosity_arguments(parser)
    parser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of an error")
    return parser


def shipped_cases() -> tuple[str, ...] | None:
    """The cases of the shipped DBC, for --case's choices (None if it cannot be read: the
    DBC a node loads checks the case again, and says what is wrong with the file)."""
    try:
        return load_dbc().cases
    except DbcError:
        return None


def node_flags() -> argparse.ArgumentParser:
    """The flags of a run, the same for both nodes and `hevhil run` (a parent parser)."""
    parser = argparse.ArgumentParser(add_help=False, parents=[console_flags()])
    hbus.add_bus_arguments(parser)
    run = parser.add_argument_group("run")
    run.add_argument("--clock", choices=CLOCKS, default="realtime",
                     help="realtime: 1 ms wall-clock steps; lockstep: the plant advances step k "
                          "only once the ECU's command for step k arrived (default: %(default)s)")
    run.add_argument("--case", default=DEFAULT_CASE, choices=shipped_cases(),
                     help="controller case: the DBC's Case value table (default: %(default)s)")
    run.add_argument("--config", type=Path, metavar="DIR",
                     help="folder with vehicle/scenario/controllers.yaml "
                          f"(default: {default_config_dir()})")
    run.add_argument("--dbc", type=Path, metavar="FILE", help="DBC file (default: the shipped one)")
    run.add_argument("--duration", type=seconds, metavar="S",
                     help="run length in seconds (default: the scenario's duration_s)")
    run.add_argument("--peer-timeout", type=seconds, default=10.0, metavar="S",
                     help="wall-clock seconds to wait for the other node (start-up, lockstep "
                          "steps) before failing (default: %(default)s)")
    run.add_argument("--rejoin", action="store_true",
                     help="ECU: join a run already under way (after a restart): take the step "
                          "count from the plant's heartbeat phase before actuating")
    run.add_argument("--faults", type=Path, metavar="FILE",
                     help="in-line fault plan each node applies to what it receives (default: "
                          "faults.yaml in the config folder, if there is one)")
    return parser


def node_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """A node's parser: the run's flags and this process's own outputs."""
    parser = OneLineParser(prog=prog, description=description, parents=[node_flags()])
    own = parser.add_argument_group("this node")
    own.add_argument("--summary", type=Path, metavar="FILE", help="write a JSON summary at exit")
    add_log_argument(own)
    return parser


def _raise_stopped(signum: int, _frame: FrameType | None) -> None:
    raise Stopped(signal.Signals(signum).name)


def _error_line(exc: Exception, args: argparse.Namespace) -> None:
    if getattr(args, "debug", False):
        traceback.print_exception(exc)
    log.error("%s", exc)


def main_guard(prog: str, body: Callable[[argparse.Namespace], int],
               parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    """Parse, run `body`, and turn errors into one line and an exit status."""
    args = parser.parse_args(argv)
    console.setup(prog, console.verbosity(args))
    signal.signal(signal.SIGTERM, _raise_stopped)
    try:
        return body(args)
    except PeerLost as exc:
        _error_line(exc, args)
        return EXIT_FAILED
    except HevhilError as exc:
        _error_line(exc, args)
        return EXIT_USAGE
    except (Stopped, KeyboardInterrupt):
        log.info("stopped")
        return EXIT_INTERRUPTED
