"""`python -m benchmarks.first_second [--runs N] [--seconds S]`: what the real-time warm-up buys.

Runs `hevhil run` (real-time clock, case III) N times with the warm-up and N times without it
(`HEVHIL_WARM_UP=0`), alternating, so both see the same host. Per run it reads the summary's
overruns, the overruns in the first second, the lateness max and the safe-state entries of
each node, and prints them with the load average. Run it under `.ci/host-only` so the frames
stay in a namespace of their own.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from benchmarks.procs import child_env

FIELDS = ("overruns", "overruns_first_s", "lateness_max_us")


def one_run(seconds: float, warm_up: bool, workdir: Path) -> dict:
    summary = workdir / f"run-{os.getpid()}-{warm_up}.json"
    env = child_env()
    env["HEVHIL_WARM_UP"] = "1" if warm_up else "0"
    argv = [sys.executable, "-m", "hevhil.cli", "run", "--duration", f"{seconds:g}", "-q",
            "--summary", str(summary)]
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=seconds + 120)
    row: dict = {"warm_up": warm_up, "exit": done.returncode, "load": os.getloadavg()[0]}
    if not summary.exists():
        row["error"] = (done.stderr.strip().splitlines() or ["no summary"])[-1]
        return row
    result = json.loads(summary.read_text())
    for node in ("plant", "ecu"):
        timing = result[f"{node}_timing"]
        row[node] = {key: timing[key] for key in FIELDS}
        row[node]["safe_entries"] = result[f"{node}_safety"]["safe_entries"]
        row[node]["said"] = timing.get("warm_up")  # what the node says its warm-up did
    return row


def totals(rows: list[dict], warm_up: bool) -> dict:
    chosen = [r for r in rows if r["warm_up"] is warm_up and "error" not in r]
    out: dict = {"runs": len(chosen), "clean_first_s": 0}
    for node in ("plant", "ecu"):
        out[f"{node}_overruns"] = sum(r[node]["overruns"] for r in chosen)
        out[f"{node}_overruns_first_s"] = sum(r[node]["overruns_first_s"] for r in chosen)
        out[f"{node}_safe_entries"] = sum(r[node]["safe_entries"] for r in chosen)
    out["clean_first_s"] = sum(1 for r in chosen if not r["plant"]["overruns_first_s"]
                               and not r["ecu"]["overruns_first_s"])
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.first_second",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="runs of each kind (default: 8)")
    parser.add_argument("--seconds", type=float, default=5.0, help="length of a run (default: 5)")
    parser.add_argument("--json", type=Path, help="write the rows and totals to this file")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            for warm_up in (i % 2 == 0, i % 2 != 0):  # alternate which goes first
                row = one_run(args.seconds, warm_up, Path(tmp))
                rows.append(row)
                print(json.dumps(row), flush=True)
    result = {"rows": rows, "with_warm_up": totals(rows, True),
              "without_warm_up": totals(rows, False)}
    print(json.dumps({k: result[k] for k in ("with_warm_up", "without_warm_up")}, indent=1))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
