"""cyclictest (Debian's rt-tests) as the machine's own lateness baseline, in the same run.

cyclictest sleeps to absolute 1 ms deadlines in C (clock_nanosleep) and records how late each
wake-up was: the best a 1 ms loop can do on this machine, under its load, at that moment.
It is run with the same period, policy and priority as our loops. Its histogram (1 us bins)
gives the same nearest-rank percentiles as ours. When it is missing, `ensure()` tries apt
(rt-tests) once; if that fails the column is skipped with the reason.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess

from hevhil.runtime.clock import FIFO_PRIORITY

HIST_US = 100_000  # 100 ms of 1 us bins: anything later counts as an overflow (reported)


def ensure() -> tuple[str | None, str]:
    """The cyclictest path, or None and why not (installs rt-tests with apt if it can)."""
    path = shutil.which("cyclictest")
    if path:
        return path, "found"
    if shutil.which("apt-get") and os.geteuid() == 0:
        subprocess.run(["apt-get", "install", "-y", "--no-install-recommends", "rt-tests"],
                       capture_output=True, timeout=300, check=False)
        path = shutil.which("cyclictest")
        if path:
            return path, "installed rt-tests with apt-get"
        return None, "cyclictest missing and `apt-get install rt-tests` failed"
    return None, "cyclictest missing (install Debian's rt-tests; apt-get needs root)"


def run(path: str, seconds: float, policy: str, period_us: int = 1000) -> dict:
    """One thread at `period_us` for `seconds`: p50/p99/p99.9/max and overruns, in us."""
    loops = max(1, round(seconds * 1e6 / period_us))
    argv = [path, "-q", "-t", "1", "-i", str(period_us), "-l", str(loops), "-h", str(HIST_US)]
    argv += (["-p", str(FIFO_PRIORITY), "--policy=fifo"] if policy == "fifo" else
             ["-p", "0", "--policy=other"])
    done = subprocess.run(argv, capture_output=True, text=True, timeout=seconds * 3 + 30,
                          check=False)
    if done.returncode != 0:
        return {"error": (done.stderr or done.stdout).strip().splitlines()[-1:] or
                f"exit {done.returncode}"}
    return {**parse_histogram(done.stdout, period_us), "policy": policy,
            "argv": " ".join(argv[1:])}


def parse_histogram(text: str, period_us: int) -> dict:
    """Percentiles from cyclictest's `-h` output (lines 'bin count', '# Max Latencies: N')."""
    bins: list[tuple[int, int]] = []
    maximum, overflows = math.nan, 0
    for line in text.splitlines():
        if line.startswith("# Max Latencies:"):
            maximum = float(line.split(":")[1].split()[0])
        elif line.startswith("# Histogram Overflows:"):
            overflows = int(line.split(":")[1].split()[0])
        elif line and line[0].isdigit():
            value, count = line.split()[:2]
            if int(count):
                bins.append((int(value), int(count)))
    total = sum(c for _, c in bins) + overflows
    out: dict = {"n": total}
    for q in (50.0, 99.0, 99.9):
        out[f"p{q:g}_us"] = _rank(bins, total, q, maximum)
    out["max_us"] = maximum
    out["overruns"] = sum(c for v, c in bins if v >= period_us) + overflows
    return out


def _rank(bins: list[tuple[int, int]], total: int, q: float, maximum: float) -> float:
    if not total:
        return math.nan
    rank = max(1, math.ceil(total * q / 100.0))
    seen = 0
    for value, count in bins:
        seen += count
        if seen >= rank:
            return float(value)
    return maximum  # in the overflow
