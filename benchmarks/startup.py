"""Node start-up to the first frame: cold (compiling), warm (cached) and uncompiled.

Each variant starts `python -m ecu_node` and `python -m plant_node` in lockstep (case III, a
short run) on a port of its own while this process listens on the same bus, and takes the
time from spawning each node to its first frame on the bus (it has imported, built its model,
loaded or compiled its kernels (`warm_up`) and opened its bus), and to the first ECU_Command
(the first control step answered, both nodes up).

- cold: an empty ``NUMBA_CACHE_DIR``: every kernel compiled, by both nodes at once (with
  the default 10 s ``--peer-timeout`` the first node up gives up on the other: run
  `python -m hevhil.harness.warm` first);
- warm: the same directory again: every kernel loaded from it;
- uncompiled: ``NUMBA_DISABLE_JIT=1``, the same sources as Python (the figure before).
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from benchmarks.procs import finish_all, module_argv, start
from hevhil.canio.bus import MULTICAST_GROUP, add_bus_arguments, free_udp_port, open_bus
from hevhil.protocol.dbc import Dbc, load_dbc

VARIANTS: tuple[tuple[str, dict[str, str]], ...] = (
    ("cold", {}), ("warm", {}), ("uncompiled", {"NUMBA_DISABLE_JIT": "1"}))
NODES = {"ECU": "ecu_node", "PLANT": "plant_node"}  # DBC node -> module
RUN_S = 0.2
TIMEOUT_S = 300.0


def bus_flags(port: int) -> list[str]:
    return ["-i", "udp_multicast", "-c", MULTICAST_GROUP, "--bus-kwargs", f"port={port}"]


def _first_frames(dbc: Dbc, name: str, env: dict[str, str], workdir: Path) -> dict:
    flags = [*bus_flags(free_udp_port()), "--clock", "lockstep", "--case", "III",
             "--duration", str(RUN_S), "--peer-timeout", str(TIMEOUT_S)]
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    sender = {m.frame_id: node for node in NODES for m in dbc.sent_by(node)}
    command = dbc.message("ECU_Command").frame_id
    bus, _ = open_bus(parser.parse_known_args(flags)[0])
    first: dict[str, float] = {}
    try:
        children = {node: start(module_argv(module, *flags),
                                workdir / f"startup-{name}-{module}.log", env)
                    for node, module in NODES.items()}
        deadline = time.monotonic() + TIMEOUT_S
        while "ECU_Command" not in first and time.monotonic() < deadline:
            msg = bus.recv(timeout=0.2)
            if msg is None:
                if all(c.poll() is not None for c in children.values()):
                    break
                continue
            now = time.monotonic()
            node = sender.get(msg.arbitration_id)
            if node is not None:
                first.setdefault(node, now)
            if msg.arbitration_id == command:
                first.setdefault("ECU_Command", now)
    finally:
        bus.shutdown()
    done = dict(zip(children, finish_all(list(children.values()), TIMEOUT_S), strict=True))
    spawned = min(c.started for c in children.values())
    out: dict = {"variant": name, **{f"{n.lower()}_first_frame_s": first[n] - children[n].started
                                     for n in NODES if n in first}}
    if "ECU_Command" in first:
        out["first_command_s"] = first["ECU_Command"] - spawned
    failed = {n: d.returncode for n, d in done.items() if d.returncode}
    if failed or "ECU_Command" not in first:
        out["error"] = f"exit statuses {failed}, frames seen {sorted(first)}"
    return out


def run(workdir: Path, variants: tuple[str, ...] = tuple(dict(VARIANTS))) -> dict:
    """The variants named, in VARIANTS' order (warm after cold: the same cache directory;
    warm alone: the cache a run of this checkout uses, beside the sources)."""
    dbc = load_dbc()
    cache = workdir / "numba-cache"
    shutil.rmtree(cache, ignore_errors=True)
    env = {"NUMBA_CACHE_DIR": str(cache)} if "cold" in variants else {}
    rows = [_first_frames(dbc, name, {**env, **extra}, workdir)
            for name, extra in VARIANTS if name in variants]
    return {"run_s": RUN_S, "rows": rows}
