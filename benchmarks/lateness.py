"""Section 1: 1 ms loop lateness of the plant and the ECU beside cyclictest, per policy.

The measurements run one after another, never side by side: cyclictest for each policy
(SCHED_FIFO where permitted, then normal scheduling), then the plant loop and the ECU loop
(benchmarks.loops), each in a process of its own that runs every policy in turn. The ratio
ours / cyclictest is taken per percentile, within the same policy and the same run.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from benchmarks import cyclictest
from benchmarks.procs import run_module
from benchmarks.stats import ratio

KEYS = ("p50_us", "p99_us", "p99.9_us", "max_us")


def fifo_permitted() -> tuple[bool, str]:
    """Whether this process may use SCHED_FIFO (tried and undone at once)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        return True, "permitted"
    except (AttributeError, OSError) as exc:
        return False, f"not permitted ({getattr(exc, 'strerror', None) or exc})"


def run(seconds: float, recording: Path, workdir: Path) -> dict:
    ok, why = fifo_permitted()
    policies = ("fifo", "other") if ok else ("other",)
    path, found = cyclictest.ensure()
    out: dict = {"seconds": seconds, "period_us": 1000, "sched_fifo": why,
                 "cyclictest": found, "rows": []}
    baselines: dict[str, dict[str, Any]] = {
        p: cyclictest.run(path, seconds, p) if path else {"error": found} for p in policies}
    loops = {node: _loops(node, policies, seconds, recording, workdir)
             for node in ("plant", "ecu")}
    for policy in policies:
        base = baselines[policy]
        out["rows"].append({"loop": "cyclictest", "policy": policy, **base})
        for node, results in loops.items():
            loop = results.get(policy)
            if loop is None or "error" in results:
                out["rows"].append({"loop": node, "policy": policy, "error": results["error"]})
                continue
            row = {"loop": node, "policy": loop["policy"], **loop["lateness"],
                   "work_p50_us": loop["work"]["p50_us"], "work_p99_us": loop["work"]["p99_us"],
                   "peak_rss_mib": loop["peak_rss_mib"]}
            row["ratio_to_cyclictest"] = {k: ratio(row[k], base.get(k)) for k in KEYS}
            out["rows"].append(row)
    return out


def _loops(node: str, policies: tuple[str, ...], seconds: float, recording: Path,
           workdir: Path) -> dict:
    result = workdir / f"loop-{node}.json"
    done = run_module("benchmarks.loops",
                      ["--node", node, "--seconds", str(seconds), "--policies",
                       ",".join(policies), "--recording", str(recording), "--out", str(result)],
                      workdir / f"loop-{node}.log", len(policies) * (seconds * 4 + 60))
    if done.returncode != 0:
        return {"error": done.output.strip().splitlines()[-1:]}
    return json.loads(result.read_text(encoding="utf-8"))
