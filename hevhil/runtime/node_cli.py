"""The command line both node processes share: their flags, and how a node's run ends.

`node_flags()` is the parent parser of the flags of a run (python-can's bus flags from
`hevhil.canio.bus`, then --clock, --case, --config, --dbc, --duration or --repeat,
--peer-timeout, --rejoin, --uds-secret-file, --faults, and -v/--quiet, --debug).
`python -m plant_node`, `python -m ecu_node` and `hevhil run` all take it, so a flag added
here reaches both nodes with no second copy.
`node_parser` adds what belongs to one process (--summary, --log).

`main_guard` parses, sets up the console (`hevhil.console`), takes SIGTERM and SIGINT as
requests to stop (`hevhil.runtime.stop`) and turns the end of a run into an exit status, the
same for both nodes and `hevhil run` (README, "Exit statuses"):

    0    the run ended as planned, neither node in its safe state
    1    failed: the peer lost (at start-up, or mid-run in lockstep), a node died or hung
    2    bad input, one line naming what and where (flags, configuration, DBC, plan, bus),
         also another bench found on the bus (`hevhil.canio.own_frames`)
    3    the run ended as planned, but in a safe state (its peer gone, or it refused it)
    130  stopped by SIGINT (Ctrl-C), 143 by SIGTERM: 128 + the signal; summary and log written
"""

from __future__ import annotations

import argparse
import logging
import signal
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from hevhil import console
from hevhil.canio import bus as hbus
from hevhil.canio.recording import add_log_argument
from hevhil.config.paths import default_config_dir
from hevhil.errors import BusError, DbcError, HevhilError
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds.security import ENVIRONMENT
from hevhil.runtime import stop
from hevhil.runtime.stop import Stopped

CLOCKS = ("realtime", "lockstep")
DEFAULT_CASE = "III"
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_SAFE_STATE = 0, 1, 2, 3
EXIT_INTERRUPTED = 128 + signal.SIGINT  # Ctrl-C (and a KeyboardInterrupt)

log = logging.getLogger(__name__)


class PeerLost(BusError):
    """The other node went silent mid-run (exit status 1, not a usage error)."""


# Said where a node gives up on a peer never heard: the peer may still be compiling.
COLD_START_HINT = ("a node's first start after an install compiles its kernels for a while; "
                   "python -m hevhil.harness.warm does that ahead")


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


def laps(text: str) -> int:
    """An argparse type: a whole number of laps, 1 or more."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of laps, got {text!r}") \
            from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected 1 lap or more, got {text}")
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
    length = run.add_mutually_exclusive_group()
    length.add_argument("--duration", type=seconds, metavar="S",
                        help="run length in seconds (default: the scenario's duration_s); "
                             "past the drive cycle's end the cycle repeats")
    length.add_argument("--repeat", type=laps, metavar="N",
                        help="run N laps of the drive cycle (its last point ends a lap); the "
                             "in-line fault plan is replayed every lap")
    run.add_argument("--peer-timeout", type=seconds, default=10.0, metavar="S",
                     help="wall-clock seconds to wait for the other node (start-up, lockstep "
                          "steps) before failing (default: %(default)s)")
    run.add_argument("--rejoin", action="store_true",
                     help="ECU: join a run already under way (after a restart): take the step "
                          "count from the plant's heartbeat phase before actuating")
    run.add_argument("--uds-secret-file", type=Path, metavar="FILE",
                     help="ECU: the UDS SecurityAccess secret for calibration writes (default: "
                          f"${ENVIRONMENT}, else an insecure bench default it names at start)")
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


def _error_line(exc: Exception, args: argparse.Namespace) -> None:
    if getattr(args, "debug", False):
        traceback.print_exception(exc)
    log.error("%s", exc)


def main_guard(prog: str, body: Callable[[argparse.Namespace], int],
               parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    """Parse, run `body`, and turn errors into one line and an exit status."""
    args = parser.parse_args(argv)
    console.setup(prog, console.verbosity(args))
    try:
        with stop.taken():
            return body(args)
    except PeerLost as exc:
        _error_line(exc, args)
        return EXIT_FAILED
    except HevhilError as exc:
        _error_line(exc, args)
        return EXIT_USAGE
    except Stopped as exc:
        log.info("stopped by %s (exit status %d)", exc.name, exc.status)
        return exc.status
    except KeyboardInterrupt:
        log.info("stopped by SIGINT (exit status %d)", EXIT_INTERRUPTED)
        return EXIT_INTERRUPTED
