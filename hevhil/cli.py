"""The `hevhil` command: simulate, run, and the tools around a HIL run.

Every subcommand that opens a bus takes python-can's bus flags. Errors hevhil
raises on purpose print as one line and exit with status 2; --debug shows the
traceback as well.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence

from rich.console import Console
from rich.table import Table

from hevhil import __version__
from hevhil.errors import HevhilError
from hevhil.nodes import OneLineParser
from hevhil.paper import CASE_NAMES, METRIC_COLUMNS, TABLE5

EXIT_USAGE = 2


def _cmd_simulate(args: argparse.Namespace) -> int:
    from hevhil.config import load_config
    from hevhil.simulate import CASES, simulate

    config = load_config(args.config)
    cases = CASES if args.all else (args.case,)
    results = [simulate(config, case, quantise=not args.no_quantise).summary()
               for case in cases]
    if args.json:
        print(json.dumps(results if args.all else results[0], indent=2))
    else:
        Console().print(comparison_table(results))
    return 0


def comparison_table(results: Sequence[dict]) -> Table:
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


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", parents=[common_parser()],
                       help="run plant and ECU in one process (no bus)")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--case", choices=("I", "II", "III"), default="III")
    which.add_argument("--all", action="store_true", help="all three cases beside Table 5")
    p.add_argument("--config", metavar="DIR", help="folder with vehicle/scenario/controllers.yaml")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--no-quantise", action="store_true",
                   help="skip the DBC encode/decode between plant and ECU")
    p.set_defaults(func=_cmd_simulate)


def _add_run(sub: argparse._SubParsersAction) -> None:
    from hevhil.runner import add_run_arguments

    p = sub.add_parser("run", parents=[common_parser()],
                       help="the HIL run: plant and ECU as two processes over CAN")
    add_run_arguments(p)
    p.set_defaults(func=_checked_run)


def _checked_run(args: argparse.Namespace) -> int:
    """`hevhil run`, after checking here what both nodes would refuse (one line, status 2)."""
    from hevhil import bus as hbus
    from hevhil.config import load_config
    from hevhil.dbc import load_dbc
    from hevhil.nodes import fault_plan
    from hevhil.recording import check_log_path
    from hevhil.runner import run

    fault_plan(args, load_config(args.config), load_dbc(args.dbc))  # faults.yaml, if any
    if args.log is not None:
        check_log_path(args.log)
    if any(getattr(args, d, None) for d in ("interface", "channel", "bus_kwargs")):
        bus, _ = hbus.open_bus(args, receive_ids=[])  # a bus the nodes could not open either
        bus.shutdown()
    return run(args)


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


def _add_tool(sub: argparse._SubParsersAction, name: str, summary: str) -> None:
    module = importlib.import_module(f"hevhil.{name}")
    p = sub.add_parser(name, parents=[common_parser()], help=summary)
    getattr(module, f"add_{name}_arguments")(p)
    p.set_defaults(func=getattr(module, f"run_{name}"))


def common_parser() -> argparse.ArgumentParser:
    """Flags every subcommand takes (so `hevhil run --debug` works as well)."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of an error")
    return common


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="hevhil", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"hevhil {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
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
    try:
        return int(args.func(args) or 0)
    except HevhilError as exc:
        if args.debug:
            raise
        print(f"hevhil: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
