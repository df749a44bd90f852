"""`python -m ecu_node`: the controller as a CAN node (see ecu_node.node)."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from typing import Any

from ecu_node.diag.wiring import LoopDiagnostics, open_diagnostics
from ecu_node.node import NODE, EcuNode
from hevhil.runtime.node_cli import main_guard, node_parser
from hevhil.runtime.nodes import duration_s, run_to_summary, start

log = logging.getLogger("ecu_node")


def _report(node: EcuNode, summary: dict[str, Any]) -> None:
    timing = summary["timing"]
    deadline = f"overruns {timing['overruns']}" if timing["paced"] else "lockstep: no deadline"
    log.info("%d control steps; response p50 %.0f us p99 %.0f us max %.0f us; %s",
             node.k + 1, timing["lateness_p50_us"], timing["lateness_p99_us"],
             timing["lateness_max_us"], deadline)


def _run(args: argparse.Namespace) -> int:
    started = start(args, NODE)
    node = EcuNode(started, args.case, args.clock == "realtime", args.peer_timeout)
    n_control = started.timing.control_steps(duration_s(args, started.config))
    try:
        opened = open_diagnostics(args, started.dbc, node.ecu.calibration(),
                                  lambda changes: node.ecu.calibrate(changes))
    except BaseException:
        started.close()
        raise
    if opened is not None:
        node.diagnose(LoopDiagnostics(opened[0], started.dbc, started.events))
    try:
        return run_to_summary(started, lambda: node.run(n_control),
                              lambda: node.summary(args.clock, args.case), args.summary,
                              lambda summary: _report(node, summary))
    finally:
        if opened is not None:
            opened[1].shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    parser = node_parser("ecu_node", "The hybrid controller as a CAN node (the MicroAutoBox's "
                                     "role).")
    return main_guard("ecu", _run, parser, argv)


if __name__ == "__main__":
    sys.exit(main())
