"""`python -m plant_node`: the plant as a CAN node (see plant_node.node)."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from typing import Any

from hevhil.runtime.node_cli import main_guard, node_parser
from hevhil.runtime.nodes import duration_s, run_to_summary, start, timing_line
from plant_node.node import NODE, PlantNode

log = logging.getLogger("plant_node")


def _run(args: argparse.Namespace) -> int:
    started = start(args, NODE)
    n_control = started.timing.control_steps(duration_s(args, started.config))
    node = PlantNode(started, args.peer_timeout, n_control)
    loop = node.run_lockstep if args.clock == "lockstep" else node.run_realtime

    def report(summary: dict[str, Any]) -> None:
        log.info("%d steps in %.2f s; %s", node.steps_done, summary["wall_s"],
                 timing_line(summary["timing"]))

    return run_to_summary(started, lambda: loop(n_control),
                          lambda: node.summary(args.clock, args.case), args.summary, report)


def main(argv: Sequence[str] | None = None) -> int:
    parser = node_parser("plant_node", "The HEV plant as a CAN node (the SCALEXIO's role).")
    return main_guard("plant", _run, parser, argv)


if __name__ == "__main__":
    sys.exit(main())
