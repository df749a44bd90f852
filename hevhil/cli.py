"""The `hevhil` command: simulate, run, and the tools around a HIL run.

Every subcommand that opens a bus takes python-can's bus flags, and every one takes
-v/--quiet and --debug. Diagnostics go to stderr as `hevhil COMMAND: ...`; errors hevhil
raises on purpose are one line, `hevhil: error: ...`, and exit status 2; --debug shows the
traceback as well.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import logging
import sys
from collections.abc import Callable, Sequence
from typing import Any

from hevhil import __version__, console
from hevhil.errors import HevhilError
from hevhil.runtime.node_cli import (
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    OneLineParser,
    console_flags,
)
from hevhil.runtime.stop import Stopped

log = logging.getLogger(__name__)


# One module (or package) per command: each `hevhil.tools.NAME` has add_NAME_arguments and
# run_NAME, and parser_options() when its parser is not the usual one.
TOOLS = (
    ("run", "the HIL run: plant and ECU as two processes over CAN"),
    ("simulate", "run plant and ECU in one process (no bus)"),
    ("monitor", "live console: signals, periods, staleness, E2E errors, bus load"),
    ("dump", "one line per frame in candump's format (any bus)"),
    ("sweep", "robustness sweep of in-process runs on a Dask cluster"),
    ("report", "Table 5 beside the paper's, as Markdown/JSON, with the figures"),
    ("inject", "a third node putting a timed fault plan on the bus"),
    ("diag", "UDS tester: DTCs, live values, calibration writes, reset (the diag extra)"),
    ("dashboard", "live dashboard in the browser: plots, message health, every signal"),
    ("export", "a frame log in another format (.log/.asc/.blf/.mf4); --decode: MDF 4 signals"),
    ("replay", "a recorded run played back into one node, its answers compared signal by signal"),
    ("busload", "worst-case bus load of the DBC's cyclic frames, and the UDS budget"),
)


# What a command needs beyond the base install, and the extra that brings it: checked before
# the command does any work, so a missing one is one line naming the extra, never a traceback
# after minutes of runs. (`hevhil diag`, `hevhil dashboard`, `hevhil replay --figure` and
# `.mf4` logs check their own, as early.)
NEEDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "report": ("plot", ("matplotlib",)),
    "sweep": ("sweep", ("distributed", "pandas", "matplotlib", "pyarrow")),
}


def installed(module: str) -> bool:
    """Whether `module` can be imported (without importing it)."""
    if module in sys.modules:
        return sys.modules[module] is not None
    return importlib.util.find_spec(module) is not None


def missing_extra(command: str) -> str | None:
    """The one line naming what `command` needs and the extra to install, or None."""
    extra, modules = NEEDS.get(command, ("", ()))
    missing = [m for m in modules if not installed(m)]
    if not missing:
        return None
    return (f"hevhil {command} needs {', '.join(missing)}, not installed here: "
            f"pip install 'hevhil[{extra}]' (or 'hevhil[all]' for every tool)")


def _add_tool(sub: Any, name: str, summary: str) -> None:
    try:
        module = importlib.import_module(f"hevhil.tools.{name}")
    except ImportError as exc:  # a dependency missing: the others still work, this one says why
        # every token after the name is taken as it comes (no prefix: "--plan" too)
        p = sub.add_parser(name, help=f"{summary} (unavailable)", add_help=False,
                           prefix_chars="\0")
        p.add_argument("ignored", nargs="*", help=argparse.SUPPRESS)
        p.set_defaults(func=_unavailable(name, exc))
        return
    options = getattr(module, "parser_options", lambda: {"parents": [console_flags()]})()
    p = sub.add_parser(name, help=summary, **options)
    getattr(module, f"add_{name}_arguments")(p)
    p.set_defaults(func=getattr(module, f"run_{name}"))


def _unavailable(name: str, exc: ImportError) -> Callable[[argparse.Namespace], int]:
    def refuse(_args: argparse.Namespace) -> int:
        raise HevhilError(missing_extra(name) or f'command "{name}" is unavailable: "{exc}"')
    return refuse


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="hevhil", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"hevhil {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                parser_class=OneLineParser,
                                help="one of these (COMMAND --help for its options)")
    for name, summary in TOOLS:
        _add_tool(sub, name, summary)
    return parser


_TOP_LEVEL_FLAGS = ("-h", "--help", "--version", "--debug")


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    if not args_list or args_list[0].startswith("-") and args_list[0] not in _TOP_LEVEL_FLAGS:
        args_list = ["run", *args_list]   # `hevhil` alone is `hevhil run`
    parser = build_parser()
    args = parser.parse_args(args_list)
    # the command's own tokens, as typed (`hevhil run` forwards them to the nodes)
    args.tokens = args_list[args_list.index(args.command) + 1:]
    console.setup(f"hevhil {args.command}", console.verbosity(args), error_prog="hevhil")
    try:
        problem = missing_extra(args.command)
        if problem is not None:
            raise HevhilError(problem)
        return int(args.func(args) or 0)
    except HevhilError as exc:
        if args.debug:
            raise
        log.error("%s", exc)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except Stopped as exc:  # a second signal while a run was stopping
        log.info("stopped by %s at once (exit status %d)", exc.name, exc.status)
        return exc.status


if __name__ == "__main__":
    sys.exit(main())
