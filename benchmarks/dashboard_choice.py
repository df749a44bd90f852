"""The dashboard's library, chosen by measurement: Starlette + websockets + uPlot (what
`hevhil dashboard` is) against a Bokeh server streaming the same rows (benchmarks.bokeh_dashboard).

    python -m benchmarks.dashboard_choice [--seconds S] [--out DIR]     (needs bokeh installed)

One realtime case III run (~1.5 k frames/s) on a port of its own; each server in turn, for S
seconds, judging the same frames into the same state, with one headless Chromium page open on
it: the server's and Chromium's CPU (% of one core), updates per second, frame-to-screen
latency as the page measures it, and the page's weight (every response body it loaded).
Writes DIR/dashboard-choice.json and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import socket
import sys
from pathlib import Path

from benchmarks import browser
from benchmarks.dashboard_bench import WAIT_S, dashboard_argv, on_phase, realtime_pair
from benchmarks.hil import bus_flags
from benchmarks.procs import finish_all, module_argv
from hevhil.canio.bus import free_udp_port

KEYS = ("dashboard_cpu_pct", "chromium_cpu_pct", "updates_per_s", "latency_p50_ms",
        "latency_p99_ms", "latency_max_ms", "page_kib")


def free_tcp_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def measure(seconds: float, out: Path) -> dict:
    from playwright.sync_api import sync_playwright

    port = free_udp_port()
    plant, ecu, _ = realtime_pair(port, 2 * seconds + 20, out)
    servers = {"starlette+uPlot (hevhil dashboard)": dashboard_argv(port),
               "bokeh server": module_argv("benchmarks.bokeh_dashboard", "--port",
                                           str(free_tcp_port()), *bus_flags(port))}
    result = {}
    try:
        plant.wait_for("plant: t=1 s", WAIT_S)
        with sync_playwright() as playwright:
            for index, (name, argv) in enumerate(servers.items()):
                figures = on_phase(playwright, argv, seconds, out / f"choice-{index}.log")
                figures.pop("window_ns")
                result[name] = figures
        finish_all([plant, ecu], 120 + 40 * seconds)
    finally:
        plant.kill()
        ecu.kill()
    return result


def table(result: dict) -> str:
    lines = ["| server | " + " | ".join(KEYS) + " |", "|---" * (len(KEYS) + 1) + "|"]
    for name, figures in result.items():
        cells = [f"{figures[k]:.3g}" if isinstance(figures.get(k), float) else str(figures.get(k))
                 for k in KEYS]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.dashboard_choice")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--out", type=Path, default=Path("bench-results"))
    args = parser.parse_args()
    problem = browser.missing() or (None if importlib.util.find_spec("bokeh") else
                                    "bokeh is not installed: pip install bokeh")
    if problem:
        print(f"dashboard_choice: {problem}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    result = measure(args.seconds, args.out)
    (args.out / "dashboard-choice.json").write_text(json.dumps(result, indent=2) + "\n",
                                                    encoding="utf-8")
    print(table(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
