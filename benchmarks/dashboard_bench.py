"""Section 7: the dashboard beside a realtime HIL run (case III, ~1.5 k frames/s).

One realtime run of `python -m ecu_node` and the probed plant (benchmarks.plant_probe) on a
port of its own, in phases of equal length: off, on, off, on (`pairs` of them). "On" is
`hevhil dashboard` on the run's bus with a headless Chromium page open on it (Debian's,
through Playwright); "off" is neither. The plant's per-step lateness is split by the phase
its deadline fell in, so the nodes' lateness with and without the dashboard is compared
within the same run; each phase's own figures are kept too, so the spread between two "off"
phases (the host's noise) stands beside the difference between off and on.
While on: the dashboard's and Chromium's CPU (from /proc, % of one core), the page's updates
per second, frame-to-screen latency (the newest frame's kernel receive time to the second
animation frame after the update that carried it, measured in the page) and page weight.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import tempfile
import time
import urllib.request
from collections.abc import Sequence
from pathlib import Path

from benchmarks import browser, machine
from benchmarks.hil import bus_flags
from benchmarks.procs import Child, finish_all, module_argv, start
from benchmarks.stats import percentile, ratio, summarise_ns
from hevhil.canio.bus import free_udp_port

PHASES = ("off", "on", "off", "on")
MARGIN_S = 120.0  # the run outlasts the phases and their start-ups; it is stopped after them
WAIT_S = 60.0
TICK_S = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of one process so far (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / TICK_S


def descendants(pid: int, name: str) -> list[int]:
    """Processes under `pid` (any depth) whose command name contains `name`."""
    parents: dict[int, int] = {}
    names: dict[int, str] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            names[int(entry.name)] = stat[stat.index("(") + 1:stat.rindex(")")]
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = [], {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier}
        found += [p for p in frontier if name in names.get(p, "")]
    return found


def wait_in_log(child: Child, pattern: str) -> re.Match[str]:
    """The first match of `pattern` in a line of the child's output (waited on, bounded)."""
    found: list[re.Match[str]] = []

    def seen(lines: list[str]) -> bool:
        found[:] = [m for m in map(re.compile(pattern).search, lines) if m][:1]
        return bool(found)

    child.wait_until(seen, WAIT_S, f"no {pattern!r}")
    return found[0]


def dashboard_argv(port: int) -> list[str]:
    return module_argv("hevhil.cli", "dashboard", "--port", "0", *bus_flags(port))


def on_phase(playwright, argv: list[str], phase_s: float, log: Path) -> dict:
    """Start the server `argv` and a page on it, measure for `phase_s`, close both."""
    dash = start(argv, log)
    chromium = browser.launch(playwright)
    try:
        url = wait_in_log(dash, r"serving (http://\S+)").group(1)
        page = chromium.new_page()
        weights: list[int] = []
        page.on("response", lambda r: weights.append(_body_size(r)))
        page.goto(url)
        page.wait_for_function("window.dashboard && window.dashboard.updates > 0 && "
                               "window.dashboard.latency.length", timeout=WAIT_S * 1000)
        chrome = descendants(os.getpid(), "chrom")
        started = time.monotonic_ns()
        cpu0 = cpu_s(dash.pid), sum(cpu_s(p) for p in chrome)
        updates0 = page.evaluate("window.dashboard.updates")
        page.evaluate("window.dashboard.latency = []")
        time.sleep(phase_s)  # the measurement window itself
        ended = time.monotonic_ns()
        cpu1 = cpu_s(dash.pid), sum(cpu_s(p) for p in chrome)
        updates, latency = page.evaluate("[window.dashboard.updates, window.dashboard.latency]")
        frames_per_s = _frames_per_s(url)
    finally:
        chromium.close()
        dash.kill()
    wall = (ended - started) / 1e9
    ordered = sorted(x * 1e3 for x in latency)
    return {"window_ns": (started, ended), "dashboard_cpu_pct": 100 * (cpu1[0] - cpu0[0]) / wall,
            "chromium_cpu_pct": 100 * (cpu1[1] - cpu0[1]) / wall,
            "updates_per_s": (updates - updates0) / wall, "latency_n": len(ordered),
            "latency_p50_ms": percentile(ordered, 50), "latency_p99_ms": percentile(ordered, 99),
            "latency_max_ms": ordered[-1] if ordered else None,
            "page_kib": sum(weights) / 1024, "bus_frames_per_s": frames_per_s}


def _frames_per_s(url: str) -> float | None:
    """The bus rate the dashboard saw (None from a server without /api/view)."""
    try:
        with urllib.request.urlopen(url + "api/view", timeout=10) as answer:
            return float(json.loads(answer.read())["frames_per_s"])
    except OSError:
        return None


def _body_size(response) -> int:
    try:
        return len(response.body())
    except Exception:  # noqa: BLE001 - a websocket upgrade or redirect has no body
        return 0


def realtime_pair(port: int, seconds: float, workdir: Path,
                  prefix: Sequence[str] = ()) -> tuple[Child, Child, Path]:
    """(plant, ECU, the plant's samples file) of a realtime case III run on `port`
    (`prefix`: a command to start them under, e.g. taskset)."""
    flags = [*bus_flags(port), "--clock", "realtime", "--case", "III",
             "--duration", f"{seconds:g}"]
    samples_file = workdir / "dashboard-plant-samples.json"
    ecu = start([*prefix, *module_argv("ecu_node", *flags)], workdir / "dashboard-ecu.log")
    plant = start([*prefix, *module_argv("benchmarks.plant_probe", *flags, "--probe-out",
                                         str(workdir / "dashboard-probe.json"), "--samples-out",
                                         str(samples_file))], workdir / "dashboard-plant.log")
    return plant, ecu, samples_file


def pinned(nodes_cpu: int | None) -> tuple[list[str], str]:
    """With `nodes_cpu`: the nodes' taskset prefix, and this process (so the dashboard and
    Chromium it starts) moved to the other CPUs; what was pinned, in words."""
    if nodes_cpu is None:
        return [], "not pinned"
    others = os.sched_getaffinity(0) - {nodes_cpu}
    if not others:
        raise ValueError(f"--pin-nodes {nodes_cpu}: no other CPU is left for the browser")
    os.sched_setaffinity(0, others)
    return (["taskset", "-c", str(nodes_cpu)],
            f"nodes on CPU {nodes_cpu}, viewer on {sorted(others)}")


def run(phase_s: float, workdir: Path, pairs: int = len(PHASES) // 2,
        nodes_cpu: int | None = None) -> dict:
    phases = ("off", "on") * pairs
    problem = browser.missing()
    if problem is not None:
        return {"skipped": problem}
    from playwright.sync_api import sync_playwright

    port = free_udp_port()
    prefix, pinning = pinned(nodes_cpu)
    plant, ecu, samples_file = realtime_pair(port, len(phases) * phase_s + MARGIN_S, workdir,
                                             prefix)
    windows: dict[str, list[tuple[int, int]]] = {"off": [], "on": []}
    opened: list[dict] = []
    try:
        plant.wait_for("plant: t=1 s", WAIT_S)  # the loop is running
        with sync_playwright() as playwright:
            for index, phase in enumerate(phases):
                if phase == "on":
                    opened.append(on_phase(playwright, dashboard_argv(port), phase_s,
                                           workdir / f"dashboard-{index}.log"))
                    windows["on"].append(opened[-1].pop("window_ns"))
                else:
                    started = time.monotonic_ns()
                    time.sleep(phase_s)  # the measurement window: nothing else runs
                    windows["off"].append((started, time.monotonic_ns()))
        alive = plant.poll() is None  # the run must have outlasted the phases
        plant.signal(signal.SIGTERM)  # the probe writes its samples as it stops
        ecu.signal(signal.SIGTERM)
        done_plant, _ = finish_all([plant, ecu], 60)
    finally:
        plant.kill()
        ecu.kill()
    if not alive:
        return {"error": done_plant.output.strip().splitlines()[-3:]}
    return {"phase_s": phase_s, "phases": list(phases), "pinning": pinning, "each_open": opened,
            "load_end": machine.load_average(),
            **_lateness(json.loads(samples_file.read_text(encoding="utf-8")), windows),
            "open": _mean(opened)}


def _lateness(samples: dict, windows: dict[str, list[tuple[int, int]]]) -> dict:
    """The plant's lateness per condition, by the phase each step's deadline fell in."""
    t0, period = samples["t0_ns"], samples["period_ns"]
    split: dict[str, list[int]] = {name: [] for name in windows}
    for i, lateness in enumerate(samples["lateness_ns"]):
        due = t0 + i * period
        for name, spans in windows.items():
            if any(start <= due < end for start, end in spans):
                split[name].append(lateness)
    out: dict[str, object] = {f"plant_lateness_{name}": summarise_ns(values, period)
                              for name, values in split.items()}
    on, off = summarise_ns(split["on"]), summarise_ns(split["off"])
    out["p99_on_over_off"] = ratio(on["p99_us"], off["p99_us"])
    phases = sorted((start, end, name) for name, spans in windows.items()
                    for start, end in spans)
    out["each_phase"] = [{"phase": name, **_phase_figures(samples, start, end)}
                         for start, end, name in phases]
    return out


def _phase_figures(samples: dict, start_ns: int, end_ns: int) -> dict:
    """p50 / p99 / max and overruns of the steps due in one phase."""
    t0, period = samples["t0_ns"], samples["period_ns"]
    first = max(0, -(-(start_ns - t0) // period))
    last = max(first, -(-(end_ns - t0) // period))
    return summarise_ns(samples["lateness_ns"][first:last], period)


def _mean(phases: list[dict]) -> dict:
    """Each figure averaged over the "on" phases (maxima: the larger)."""
    keys = phases[0].keys() if phases else ()
    return {k: (_max if k.endswith("max_ms") else _avg)([p[k] for p in phases]) for k in keys}


def _max(values: list) -> float | None:
    numbers = [v for v in values if v is not None]
    return max(numbers) if numbers else None


def _avg(values: list) -> float | None:
    numbers = [v for v in values if v is not None]
    return sum(numbers) / len(numbers) if numbers else None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.dashboard_bench",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--phase-s", type=float, default=10.0, help="seconds a phase (default 10)")
    parser.add_argument("--pairs", type=int, default=2, help="off/on pairs (default 2)")
    parser.add_argument("--pin-nodes", type=int, metavar="CPU",
                        help="run both nodes on this CPU and the dashboard and Chromium on the "
                             "others (default: no pinning)")
    parser.add_argument("--json", type=Path, help="write the result to this file")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        result = run(args.phase_s, Path(tmp), args.pairs, args.pin_nodes)
    text = json.dumps(result, indent=1, default=str)
    print(text)
    if args.json:
        args.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
