"""`hevhil simulate`: plant and ECU in one process (no bus), beside the paper's Table 5."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from typing import Any

from rich.console import Console
from rich.table import Table

from hevhil.analysis.paper import CASE_NAMES, METRIC_COLUMNS, TABLE5
from hevhil.config import load_config
from hevhil.harness.simulate import simulate
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime import metrics
from hevhil.runtime.drive_cycle import check_laps
from hevhil.runtime.node_cli import DEFAULT_CASE, shipped_cases


def add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    which = p.add_mutually_exclusive_group()
    which.add_argument("--case", default=DEFAULT_CASE, choices=shipped_cases(),
                       help="the DBC's Case value table (default: %(default)s)")
    which.add_argument("--all", action="store_true", help="every case beside Table 5")
    p.add_argument("--config", metavar="DIR", help="folder with vehicle/scenario/controllers.yaml")
    p.add_argument("--dbc", metavar="FILE",
                   help="the DBC the link encodes with and whose control period the loop runs "
                        "at (default: the shipped one)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--no-quantise", action="store_true",
                   help="skip the DBC encode/decode between plant and ECU")


def run_simulate(args: argparse.Namespace) -> int:
    dbc = load_dbc(args.dbc)
    config = load_config(args.config)
    if not args.all:
        dbc.case_code(args.case)  # a case the DBC's Case table lacks: one line
    check_laps(config.scenario.drive_cycle, config.scenario.duration_s,
               dbc.control_period_ns / 1e9, f"{config.folder}/scenario.yaml")
    cases = dbc.cases if args.all else (args.case,)
    results = [simulate(config, case, dbc=dbc, quantise=not args.no_quantise).summary()
               for case in cases]
    if args.json:
        print(json.dumps(results if args.all else results[0], indent=2))
    else:
        Console().print(comparison_table(results))
    return 0


def no_slip_note(results: Sequence[dict[str, Any]]) -> str | None:
    """Why a row shows n/a: the cases whose run ended before the clutch slipped."""
    empty = [r for r in results if _missing(r.get("slip_start_s"))]
    if not empty:
        return None
    ends = [r["t_end_s"] for r in empty if r.get("t_end_s") is not None]
    return metrics.no_slip_reason(", ".join(r["case"] for r in empty),
                                  max(ends) if ends else None)


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _ours(value: Any, spec: str) -> str:
    return "n/a" if _missing(value) else format(value, spec)


def comparison_table(results: Sequence[dict[str, Any]]) -> Table:
    """Our metrics beside the paper's Table 5, one row per case; a case with no slip phase
    reads n/a, and the caption says why."""
    table = Table(title="hevhil vs. the paper's Table 5 (ours / paper)",
                  caption=no_slip_note(results), caption_justify="left")
    table.add_column("case")
    for _, title in METRIC_COLUMNS:
        table.add_column(title, justify="right")
    table.add_column("slip (s)", justify="right")
    for result in results:
        paper = TABLE5[result["case"]]
        cells = [f"{_ours(result[key], '.3g')} / {paper[key]:.4g}" for key, _ in METRIC_COLUMNS]
        slip = "n/a" if _missing(result["slip_start_s"]) else \
            f"{result['slip_start_s']:.2f}-{result['slip_end_s']:.2f}"
        table.add_row(f"{result['case']} ({CASE_NAMES[result['case']]})", *cells, slip)
    return table
