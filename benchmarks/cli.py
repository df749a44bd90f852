"""`python -m benchmarks [--quick] [--out DIR]`: every section, then bench.json and bench.md.

Full run (the README's figures): 30 s per loop-lateness measurement (x 3 loops x 2 policies),
a 30 s realtime HIL run, the 30 s scenario per case in process and in lockstep, then the same
by the pure-Python code before the compiled hot path (the git tag `pure-python`, or `--before
REF`), node start-up cold / warm / uncompiled, the sweep, and a realtime run with the dashboard
off, on, off, on for 10 s each.
`--quick` (CI: proves the benchmarks still run, whole run well under a minute) shortens
everything to fractions of a second and skips the sweep; its figures mean nothing.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from collections.abc import Sequence
from pathlib import Path

from benchmarks import (
    baseline,
    busload_bench,
    codec_bench,
    dashboard_bench,
    hil,
    lateness,
    machine,
    report,
    speed,
    startup,
    sweep_bench,
)
from hevhil import console
from hevhil.config import load_config
from hevhil.config.paths import default_config_dir
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.nodes import jsonable

log = logging.getLogger(__name__)
FULL = {"loop_s": 30.0, "realtime_s": 30.0, "scenario_s": None, "lockstep_s": None,
        "codec_frames": 2000, "sweep": True, "dashboard_phase_s": 10.0,
        "startup": ("cold", "warm", "uncompiled")}
QUICK = {"loop_s": 0.4, "realtime_s": 0.6, "scenario_s": 0.2, "lockstep_s": 0.4,
         "codec_frames": 50, "sweep": False, "dashboard_phase_s": 0.5,
         "startup": ("warm",)}  # cold compiles for a minute: not in the smoke run


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m benchmarks",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI smoke size (figures mean nothing)")
    parser.add_argument("--out", type=Path, default=Path("bench-results"), metavar="DIR",
                        help="where bench.json, bench.md and the logs go (default: %(default)s)")
    parser.add_argument("--cases", help="in-process cases, comma-separated (default: all)")
    parser.add_argument("--before", default=baseline.BEFORE, metavar="REF",
                        help="the git ref measured as the figures before (default: %(default)s)")
    console.add_verbosity_arguments(parser)
    return parser


def _step(name: str, fn, *args):
    log.info("%s ...", name)
    started = time.perf_counter()
    try:
        result = fn(*args)
    except Exception as exc:  # noqa: BLE001 - one broken section must not lose the others'
        result = {"error": f"{type(exc).__name__}: {exc}"}
    log.info("%s done in %.1f s", name, time.perf_counter() - started)
    return result


def run(quick: bool, out: Path, cases: tuple[str, ...], before: str = baseline.BEFORE
        ) -> dict:
    size = QUICK if quick else FULL
    out.mkdir(parents=True, exist_ok=True)
    config, dbc = load_config(default_config_dir()), load_dbc()
    scenario_s = size["scenario_s"] or float(config.scenario.duration_s)
    info = machine.describe()
    result: dict = {"machine": {**info, "load_start": info.pop("loadavg_1_5_15"),
                                "mode": "quick (smoke only)" if quick else "full"}}
    recording = out / "recording-III.json"
    # Speed first: it records the case III run that the loop benchmark replays.
    result["speed"] = _step("in-process speed and ECU step", speed.run, config,
                            tuple(dict.fromkeys((*cases, "III"))), scenario_s, recording)
    result["codec"] = _step("codec", codec_bench.run, dbc, size["codec_frames"])
    result["loop_lateness"] = _step("loop lateness vs cyclictest", lateness.run,
                                    size["loop_s"], recording, out)
    result["realtime"] = _step("realtime HIL run", hil.realtime, size["realtime_s"], out)
    result["lockstep"] = _step("lockstep HIL run", hil.lockstep,
                               size["lockstep_s"] or scenario_s, out)
    result["before"] = (_step(f"the same by the pure-Python code ({before})", baseline.measure,
                              tuple(dict.fromkeys((*cases, "III"))), scenario_s,
                              size["lockstep_s"] or scenario_s, out / "before", before)
                        if not quick else {"skipped": "--quick"})
    result["startup"] = _step("node start-up", startup.run, out, size["startup"])
    result["sweep"] = (_step("sweep", sweep_bench.run, out) if size["sweep"]
                       else {"skipped": "--quick"})
    result["dashboard"] = _step("dashboard beside a realtime run", dashboard_bench.run,
                                size["dashboard_phase_s"], out)
    static = busload_bench.static(dbc)
    result["bus_load"] = {"static": static,
                          "measured": busload_bench.measured(result["realtime"], static["bitrate"])}
    result["memory"] = _memory(result)
    result["machine"]["load_end"] = machine.load_average()
    return result


def _memory(result: dict) -> dict[str, float]:
    """Peak RSS (MiB) of each node process, as the kernel accounted it."""
    mem: dict[str, float] = {}
    for clock in ("realtime", "lockstep"):
        for node, value in result[clock].get("peak_rss_mib", {}).items():
            probed = ", probed" if clock == "realtime" and node == "plant" else ""
            mem[f"{node} node ({clock}{probed})"] = value
    for row in result["loop_lateness"].get("rows", []):
        if "peak_rss_mib" in row:
            mem[f"{row['loop']} loop ({row['policy']})"] = row["peak_rss_mib"]
    return mem


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    console.setup("bench", console.verbosity(args))
    known = load_dbc().cases
    cases = known if args.cases is None else tuple(c.strip() for c in args.cases.split(",")
                                                   if c.strip())
    result = run(args.quick, args.out, cases, args.before)
    (args.out / "bench.json").write_text(json.dumps(jsonable(result), indent=2) + "\n",
                                         encoding="utf-8")
    text = report.render(result)
    (args.out / "bench.md").write_text(text + "\n", encoding="utf-8")
    print(text)
    log.info("wrote %s and %s", args.out / "bench.json", args.out / "bench.md")
    failed = broken(result)
    for name in failed:
        log.error("section %s failed: see its error in bench.json", name)
    return 1 if failed or math.isnan(result["bus_load"]["measured"].get("load_pct", 0.0)) else 0


def broken(result: dict) -> list[str]:
    """The sections that failed, and the rows of our own loops that did (a row of cyclictest,
    a tool of the host's that may be missing, is not ours to fail on)."""
    failed = [k for k, v in result.items() if isinstance(v, dict) and "error" in v]
    rows = result.get("loop_lateness", {}).get("rows", [])
    failed += [f"loop_lateness/{row['loop']} ({row.get('policy', '?')})" for row in rows
               if "error" in row and row.get("loop") != "cyclictest"]
    return failed
