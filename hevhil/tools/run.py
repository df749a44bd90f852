"""`hevhil run`: the HIL run, plant and ECU as two processes over CAN (`hevhil.harness.runner`).

It takes the nodes' own flags (`node_flags()`, as a parent parser) and checks here what both
nodes would refuse, so a bad flag is one line and status 2 before any process starts.
"""

from __future__ import annotations

import argparse
from typing import Any

from hevhil.canio import bus as hbus
from hevhil.canio.recording import check_log_path
from hevhil.config import load_config
from hevhil.errors import ConfigError
from hevhil.harness.runner import add_run_arguments as add_own_arguments
from hevhil.harness.runner import run
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.node_cli import node_flags
from hevhil.runtime.nodes import LoopTiming, duration_s, fault_plan, run_laps


def parser_options() -> dict[str, Any]:
    # allow_abbrev off: a flag is forwarded to the nodes as typed, so it must be whole
    return {"parents": [node_flags()], "allow_abbrev": False}


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    add_own_arguments(p)


def run_run(args: argparse.Namespace) -> int:
    """`hevhil run`, after checking here what both nodes would refuse (one line, status 2)."""
    dbc = load_dbc(args.dbc)
    LoopTiming.from_dbc(dbc)
    dbc.case_code(args.case)
    config = load_config(args.config)
    run_laps(args, config, dbc, fault_plan(args, config, dbc))  # faults.yaml, if any
    if args.log is not None:
        check_log_path(args.log)
    if args.summary is not None and not args.summary.parent.is_dir():
        raise ConfigError(f"{args.summary}: --summary: folder {args.summary.parent} does not "
                          "exist")
    if any(getattr(args, d, None) for d in ("interface", "channel", "bus_kwargs")):
        bus, _ = hbus.open_bus(args, receive_ids=[])  # a bus the nodes could not open either
        bus.shutdown()
    return run(args, args.tokens, duration_s(args, config))
