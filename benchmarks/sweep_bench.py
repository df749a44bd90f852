"""The sweep's throughput (`hevhil sweep --plan sweeps/smoke.yaml`), read from the
throughput.json it writes; skipped with the reason when the plan or Dask is missing."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from benchmarks.procs import ROOT, run_module

PLAN = ROOT / "sweeps" / "smoke.yaml"


def run(workdir: Path, timeout_s: float = 900.0) -> dict:
    if not PLAN.is_file():
        return {"skipped": f"no plan {PLAN.relative_to(ROOT)}"}
    if importlib.util.find_spec("distributed") is None:
        return {"skipped": "dask[distributed] not installed (the project's sweep extra)"}
    out = workdir / "sweep-smoke"
    done = run_module("hevhil.cli", ["sweep", "--plan", str(PLAN), "--out", str(out)],
                      workdir / "sweep.log", timeout_s)
    throughput = out / "throughput.json"
    if done.returncode or not throughput.is_file():
        return {"error": done.output.strip().splitlines()[-1:] or [f"exit {done.returncode}"]}
    data = json.loads(throughput.read_text(encoding="utf-8"))
    return {"plan": str(PLAN.relative_to(ROOT)), "runs": data["runs"], "wall_s": data["wall_s"],
            "points_per_s": data["points_per_s"],
            "scenario_s": data["scenario_s_per_wall_s"] * data["wall_s"],
            "scenario_s_per_wall_s": data["scenario_s_per_wall_s"],
            "wall_with_startup_s": done.wall_s}
