"""`--control`: start and stop a run from the page, behind a token printed at start.

A run is `hevhil run` as a child process on the dashboard's own bus (explicit flags, so it
never takes a port of its own that the dashboard would not hear), with the chosen case, clock
and duration; a fault plan from `faults/` adds `hevhil inject --plan FILE` on the same bus,
armed on the first PLANT_Speeds. Only plans a third node can play are offered (a drop needs
the nodes' in-line hook, which `hevhil run` does not take).

The token is a fresh `secrets.token_urlsafe` per start, as Jupyter's: a request carries it as
`Authorization: token T` or `?token=T`. Missing: 401; wrong: 403. Compared in constant time. A run
started here is given the dashboard's --uds-secret-file, so the calibration panel
(`calibration`) unlocks its ECU.
"""

from __future__ import annotations

import argparse
import os
import secrets
import threading
from collections import deque
from pathlib import Path

from hevhil.canio import bus as hbus
from hevhil.errors import HevhilError
from hevhil.harness.supervisor import Child, module_argv
from hevhil.protocol.dbc import Dbc, load_dbc
from hevhil.runtime.fault_plan import load_plan
from hevhil.runtime.node_cli import CLOCKS

GRACE_S = 5.0
OUTPUT_LINES = 40


def new_token() -> str:
    return secrets.token_urlsafe(24)


def token_status(token: str, header: str | None, query: str | None) -> int:
    """200 when the request carries `token`, 401 when it carries none, 403 when another."""
    given = query
    if header:
        scheme, _, value = header.partition(" ")
        given = value.strip() if scheme.lower() in ("token", "bearer") else header
    if not given:
        return 401
    return 200 if secrets.compare_digest(given.encode(), token.encode()) else 403


def bus_flags(args: argparse.Namespace) -> list[str]:
    """The dashboard's resolved bus as explicit `hevhil run` flags."""
    config = hbus.resolve(args)
    flags = ["--interface", str(config["interface"])]
    if config.get("channel") is not None:
        flags += ["--channel", str(config["channel"])]
    if getattr(args, "bitrate", None) is not None:
        flags += ["--bitrate", str(args.bitrate)]
    kwargs = dict(getattr(args, "bus_kwargs", None) or {})
    if config["interface"] == "udp_multicast":
        kwargs.setdefault("port", config["port"])
    if kwargs:
        flags += ["--bus-kwargs", *(f"{k}={v}" for k, v in kwargs.items())]
    return flags


def bus_plans(folder: Path, dbc: Dbc) -> dict[str, Path]:
    """name -> path of the plans in `folder` a third node on the bus can play."""
    plans = {}
    for path in sorted(folder.glob("*.yaml")) if folder.is_dir() else []:
        try:
            load_plan(path, dbc, "bus")
        except HevhilError:
            continue
        plans[path.stem] = path
    return plans


class RunControl:
    """At most one run at a time: `start`, `stop`, `status` (with its output's last lines)."""

    def __init__(self, flags: list[str], plans: dict[str, Path], dbc_path: Path,
                 secret_file: Path | None = None) -> None:
        self.flags, self.plans, self.dbc_path = flags, plans, dbc_path
        # the runs' ECU gets the dashboard's secret, so the calibration panel can unlock it
        self.secret_flags = (["--uds-secret-file", str(Path(secret_file).resolve())]
                             if secret_file is not None else [])
        self.cases = load_dbc(dbc_path).cases
        self.procs: list[Child] = []
        self.output: deque[str] = deque(maxlen=OUTPUT_LINES)
        self.asked: dict[str, object] = {}
        self._lock = threading.Lock()

    def running(self) -> bool:
        return any(p.poll() is None for p in self.procs)

    def start(self, case: str, clock: str, duration: float | None, plan: str | None) -> None:
        """Start a run; ValueError naming what is wrong in the request."""
        if case not in self.cases:
            raise ValueError(f"case: expected one of {', '.join(self.cases)}, got {case!r}")
        if clock not in CLOCKS:
            raise ValueError(f"clock: expected one of {', '.join(CLOCKS)}, got {clock!r}")
        if duration is not None and not 0 < duration <= 600:
            raise ValueError(f"duration: expected 0 < s <= 600, got {duration}")
        if plan and plan not in self.plans:
            raise ValueError(f"plan: expected one of {', '.join(self.plans) or 'none'}, "
                             f"got {plan!r}")
        with self._lock:
            if self.running():
                raise ValueError("a run is already playing: stop it first")
            self.procs, self.output = [], deque(maxlen=OUTPUT_LINES)
            run = [*self.flags, "--case", case, "--clock", clock, "--dbc", str(self.dbc_path),
                   *self.secret_flags]
            if duration is not None:
                run += ["--duration", f"{duration:g}"]
            self._spawn(["run", *run])
            if plan:
                self._spawn(["inject", *self.flags, "--dbc", str(self.dbc_path), "--plan",
                             str(self.plans[plan]), "--wait-for", "PLANT_Speeds"])
            self.asked = {"case": case, "clock": clock, "duration": duration, "plan": plan}

    def stop(self) -> None:
        """SIGTERM to each child's process group (`hevhil run` stops its nodes), then SIGKILL."""
        with self._lock:
            for proc in self.procs:
                proc.stop(GRACE_S, group=True)

    def status(self) -> dict[str, object]:
        codes = [p.poll() for p in self.procs]
        return {"running": self.running(), "asked": self.asked, "exit": codes,
                "pids": [p.pid for p in self.procs],
                "output": list(self.output), "plans": sorted(self.plans),
                "cases": list(self.cases), "clocks": list(CLOCKS)}

    def _spawn(self, argv: list[str]) -> None:
        # each child leads a process group of its own, so a stop reaches `hevhil run`'s nodes
        self.procs.append(Child(argv[0], module_argv("hevhil.cli", *argv), group=0,
                                stdin_path=Path(os.devnull), on_line=self.output.append))
