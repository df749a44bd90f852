"""The `hevhil` command: simulate, run, and the tools around a HIL run.

Every subcommand that opens a bus takes python-can's bus flags, and every one takes
-v/--quiet and --debug. Diagnostics go to stderr as `hevhil COMMAND: ...`; errors hevhil
raises on purpose are one line, `hevhil: error: ...`, and exit status 2; --debug shows the
traceback as well.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
from collections.abc import Sequence
from typing import Any

from rich.console import Console
from rich.table import Table

from hevhil import __version__, console
from hevhil.dbc import load_dbc
from hevhil.errors import HevhilError
from hevhil.node_cli import (
    DEFAULT_CASE,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    OneLineParser,
    console_flags,
    node_flags,
    shipped_cases,
)
from hevhil.paper import CASE_NAMES, METRIC_COLUMNS, TABLE5

log = logging.getLogger(__name__)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from hevhil.config import load_config
    from hevhil.simulate import simulate

    dbc = load_dbc()  # the DBC the in-process link encodes with
    config = load_config(args.config)
    cases = dbc.cases if args.all else (args.case,)
    results = [simulate(config, case, quantise=not args.no_quantise).summary()
               for case in cases]
    if args.json:
        print(json.dumps(results if args.all else results[0], indent=2))
    else:
        Console().print(comparison_table(results))
    return 0


def comparison_table(results: Sequence[dict[str, Any]]) -> Table:
    """Our metrics beside the paper's Table 5, one row per case."""
    table = Table(title="hevhil vs. the paper's Table 5 (ours / paper)")
    table.add_column("case")
    for _, title in METRIC_COLUMNS:
        table.add_column(title, justify="right")
    table.add_column("slip (s)", justify="right")
    for result in results:
        paper = TABLE5[result["case"]]
        cells = [f"{result[key]:.3g} / {paper[key]:.4g}" for key, _ in METRIC_COLUMNS]
        slip = f"{result['slip_start_s']:.2f}-{result['slip_end_s']:.2f}"
        table.add_row(f"{result['case']} ({CASE_NAMES[result['case']]})", *cells, slip)
    return table


def _add_simulate(sub: Any) -> None:
    p = sub.add_parser("simulate", parents=[console_flags()],
                       help="run plant and ECU in one process (no bus)")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--case", default=DEFAULT_CASE, choices=shipped_cases(),
                       help="the DBC's Case value table (default: %(default)s)")
    which.add_argument("--all", action="store_true", help="every case beside Table 5")
    p.add_argument("--config", metavar="DIR", help="folder with vehicle/scenario/controllers.yaml")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--no-quantise", action="store_true",
                   help="skip the DBC encode/decode between plant and ECU")
    p.set_defaults(func=_cmd_simulate)


def _add_run(sub: Any) -> None:
    from hevhil.runner import add_run_arguments

    # allow_abbrev off: a flag is forwarded to the nodes as typed, so it must be whole
    p = sub.add_parser("run", parents=[node_flags()], allow_abbrev=False,
                       help="the HIL run: plant and ECU as two processes over CAN")
    add_run_arguments(p)
    p.set_defaults(func=_checked_run)


def _checked_run(args: argparse.Namespace) -> int:
    """`hevhil run`, after checking here what both nodes would refuse (one line, status 2)."""
    from hevhil import bus as hbus
    from hevhil.config import load_config
    from hevhil.nodes import LoopTiming, fault_plan
    from hevhil.recording import check_log_path
    from hevhil.runner import run

    dbc = load_dbc(args.dbc)
    LoopTiming.from_dbc(dbc)
    dbc.case_code(args.case)
    fault_plan(args, load_config(args.config), dbc)  # faults.yaml, if any
    if args.log is not None:
        check_log_path(args.log)
    if any(getattr(args, d, None) for d in ("interface", "channel", "bus_kwargs")):
        bus, _ = hbus.open_bus(args, receive_ids=[])  # a bus the nodes could not open either
        bus.shutdown()
    return run(args, args.tokens)


# The tools in modules of their own: each `hevhil.NAME` has add_NAME_arguments and run_NAME.
TOOLS = (
    ("monitor", "live console: signals, periods, staleness, E2E errors, bus load"),
    ("dump", "one line per frame in candump's format (any bus)"),
    ("sweep", "robustness sweep of in-process runs on a Dask cluster"),
    ("report", "Table 5 beside the paper's, as Markdown/JSON, with the figures"),
    ("inject", "a third node putting a timed fault plan on the bus"),
    ("diag", "UDS tester: DTCs, live values, calibration writes, reset (the diag extra)"),
    ("dashboard", "live dashboard in the browser: plots, message health, every signal"),
)


def _add_tool(sub: Any, name: str, summary: str) -> None:
    module = importlib.import_module(f"hevhil.{name}")
    p = sub.add_parser(name, parents=[console_flags()], help=summary)
    getattr(module, f"add_{name}_arguments")(p)
    p.set_defaults(func=getattr(module, f"run_{name}"))


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="hevhil", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"hevhil {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                parser_class=OneLineParser)
    _add_run(sub)
    _add_simulate(sub)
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
        return int(args.func(args) or 0)
    except HevhilError as exc:
        if args.debug:
            raise
        log.error("%s", exc)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
