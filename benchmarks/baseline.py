"""The figures before the compiled hot path, measured in the same run: `speed` and `lockstep`
again in a child process with ``NUMBA_DISABLE_JIT=1`` (the same sources run as Python, which
is what the code was before it was compiled; the golden traces show the results agree).

    NUMBA_DISABLE_JIT=1 python -m benchmarks.baseline --out DIR --scenario-s S --lockstep-s S
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from benchmarks import hil, speed
from benchmarks.procs import run_module
from hevhil.compiled import jit_disabled
from hevhil.config import load_config
from hevhil.config.paths import default_config_dir
from hevhil.runtime.nodes import jsonable

UNCOMPILED = {"NUMBA_DISABLE_JIT": "1"}


def measure(cases: tuple[str, ...], scenario_s: float, lockstep_s: float, out: Path) -> dict:
    """Run this module uncompiled in a child and return what it measured."""
    out.mkdir(parents=True, exist_ok=True)
    args = ["--out", str(out), "--scenario-s", str(scenario_s), "--lockstep-s",
            str(lockstep_s), "--cases", ",".join(cases)]
    done = run_module("benchmarks.baseline", args, out / "uncompiled.log",
                      600 + 60 * (scenario_s * len(cases) + lockstep_s), UNCOMPILED)
    if done.returncode:
        return {"error": f"exit {done.returncode}: {done.output.strip().splitlines()[-3:]}"}
    return dict(json.loads((out / "uncompiled.json").read_text(encoding="utf-8")))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.baseline")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scenario-s", type=float, required=True)
    parser.add_argument("--lockstep-s", type=float, required=True)
    parser.add_argument("--cases", default="I,II,III")
    args = parser.parse_args(argv)
    if not jit_disabled():
        parser.error("run with NUMBA_DISABLE_JIT=1 (benchmarks.baseline.measure does)")
    config = load_config(default_config_dir())
    cases = tuple(args.cases.split(","))
    result = {"speed": speed.run(config, cases, args.scenario_s,
                                 args.out / "recording-uncompiled.json"),
              "lockstep": hil.lockstep(args.lockstep_s, args.out)}
    (args.out / "uncompiled.json").write_text(json.dumps(jsonable(result), indent=2) + "\n",
                                              encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
