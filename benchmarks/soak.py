"""`python -m benchmarks.soak`: hours on the bench, real time, a fault plan replayed every lap.

    .ci/host-only python -m benchmarks.soak --minutes 60     # the README's figures
    .ci/host-only python -m benchmarks.soak --laps 4         # a look (3 minutes)

It runs `hevhil run --clock realtime --duration MINUTES*60 --faults faults/soak_lap.yaml
--log OUT/soak.blf` (the drive cycle repeats: 45 s laps, EV -> hybrid -> EV each) and beside
it cyclictest at the loops' own period and priority for the whole run (the machine's own
lateness in the same hour) and a sampler of the load average and of the CPU time the
hypervisor stole (/proc/stat), every SAMPLE_S. Then it reads the log end to end
(`hevhil.analysis.logcheck`), checks frames, counters and memory (`benchmarks.soak_checks`)
and writes OUT/soak.json and OUT/soak.md. Exit status 0 when every check held, 1 if not.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

from benchmarks import cyclictest, machine, soak_checks, soak_report
from benchmarks.procs import ROOT, child_env
from hevhil import console
from hevhil.analysis.logcheck import check_log
from hevhil.config import load_config
from hevhil.harness.supervisor import Child, module_argv
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.drive_cycle import DriveCycle
from hevhil.runtime.nodes import LoopTiming

SAMPLE_S = 5.0
DEFAULT_PLAN = ROOT / "faults" / "soak_lap.yaml"


class Sampler(threading.Thread):
    """Load average and steal share every SAMPLE_S: (unix time, load 1 min, steal 0..1)."""

    def __init__(self, every_s: float = SAMPLE_S) -> None:
        super().__init__(name="soak sampler", daemon=True)
        self.every_s = every_s
        self.samples: list[tuple[float, float, float]] = []
        self.done = threading.Event()

    def run(self) -> None:
        before = _cpu_times()
        while not self.done.wait(self.every_s):
            now = _cpu_times()
            total = sum(now) - sum(before)
            steal = (now[7] - before[7]) / total if total > 0 and len(now) > 7 else 0.0
            self.samples.append((time.time(), os.getloadavg()[0], steal))
            before = now


def udp_counters() -> dict[str, int]:
    """The kernel's UDP counters of this network namespace (/proc/net/snmp): RcvbufErrors
    counts datagrams dropped because a receiving socket's buffer was full."""
    try:
        with open("/proc/net/snmp", encoding="ascii") as snmp:
            rows = [line.split() for line in snmp if line.startswith("Udp:")]
        return dict(zip(rows[0][1:], map(int, rows[1][1:]), strict=True))
    except (OSError, IndexError, ValueError):
        return {}


def _cpu_times() -> list[int]:
    with open("/proc/stat", encoding="ascii") as stat:
        return [int(x) for x in stat.readline().split()[1:]]


def soak(duration: float, out: Path, plan: Path, config: Path | None,
         baseline: bool) -> dict[str, Any]:
    """Run the soak for `duration` s and gather everything it is judged by (see the module
    docstring)."""
    out.mkdir(parents=True, exist_ok=True)
    minutes = duration / 60.0
    log, summary = out / "soak.blf", out / "run.json"
    argv = ["run", "--clock", "realtime", "--duration", f"{duration:g}", "--faults", str(plan),
            "--log", str(log), "--summary", str(summary), "--peer-timeout", "30"]
    argv += ["--config", str(config)] if config is not None else []
    facts = machine.describe()
    cyclic: dict[str, Any] = {}
    thread = None
    if baseline:
        path, why = cyclictest.ensure()
        cyclic["found"] = why
        if path is not None:
            thread = threading.Thread(target=lambda: cyclic.update(
                cyclictest.run(path, duration, "fifo")), daemon=True)
            thread.start()
    sampler = Sampler()
    sampler.start()
    udp = udp_counters()
    started = time.time()
    run = Child("hevhil run", module_argv("hevhil.cli", *argv), cwd=ROOT, env=child_env(),
                log=out / "console.txt")
    status = run.wait(duration * 2 + 300)
    dropped = udp_counters().get("RcvbufErrors", 0) - udp.get("RcvbufErrors", 0)
    sampler.done.set()
    if thread is not None:
        thread.join(120)
    result = json.loads(summary.read_text(encoding="utf-8"))
    checked = check_log(log, load_dbc()).summary()
    n_control = LoopTiming.from_dbc(load_dbc()).control_steps(duration)
    return {"argv": ["hevhil", *argv], "exit_status": status, "minutes": minutes,
            "machine_start": facts, "loadavg_end": machine.load_average(),
            "cyclictest": cyclic, "samples": sampler.samples, "log": checked,
            "frames": soak_checks.frames(result, checked),
            "kernel_receive_buffer_drops": dropped,
            "counters": soak_checks.counters(result, checked, n_control),
            "laps": soak_checks.laps(result, sampler.samples, started),
            "memory": memory(result), "events": result.get("event_counts"),
            "plant_timing": result.get("plant_timing"), "ecu_timing": result.get("ecu_timing")}


def memory(result: dict[str, Any]) -> dict[str, Any]:
    """Both nodes' resident memory: at start, after the first lap, at the end (KiB)."""
    out = {}
    for node in ("plant", "ecu"):
        laps = result.get(f"{node}_laps") or {}
        first = (laps.get("laps") or [{}])[0].get("rss_kib")
        out[node] = {"start_kib": laps.get("rss_start_kib"), "after_lap_1_kib": first,
                     "end_kib": laps.get("rss_end_kib")}
    return out


def held(report: dict[str, Any]) -> dict[str, bool]:
    """Each check of the soak, by name."""
    counters = report["counters"]
    return {"exit status 0 or 3": report["exit_status"] in (0, 3),
            "every frame explained": soak_checks.explained(
                report["frames"], report["kernel_receive_buffer_drops"]),
            "log matches both nodes": all(row["log_matches"] for row in report["frames"]),
            "PLANT_Speeds Step exact": counters["steps_exact"],
            "plant alive counters clean": counters["plant_counters_clean"],
            "ECU alive counters clean": counters["ecu_counters_clean"],
            "ECU step count = plant's": counters["ecu_steps_match"],
            "every unanswered step explained": counters["commands_explained"],
            "every lap EV -> HYBRID -> EV": all(_full_lap(lap) for lap in report["laps"])}


def _full_lap(lap: dict[str, Any]) -> bool:
    """The lap went to HYBRID and back to EV (below V_e_max minus the hysteresis)."""
    return lap["back_to_ev_kmh"] is not None


def render(report: dict[str, Any]) -> str:
    """soak.md: the checks, memory, frames, and the laps table."""
    return soak_report.render(report, held(report))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.soak", description=__doc__)
    length = parser.add_mutually_exclusive_group()
    length.add_argument("--minutes", type=float, default=60.0,
                        help="how long (default: %(default)s; the shipped cycle: 80 laps)")
    length.add_argument("--laps", type=int, help="how many laps of the config's drive cycle")
    parser.add_argument("--out", type=Path, default=ROOT / "bench-results" / "soak")
    parser.add_argument("--faults", type=Path, default=DEFAULT_PLAN)
    parser.add_argument("--config", type=Path, help="config folder (default: the shipped one)")
    parser.add_argument("--no-baseline", action="store_true", help="no cyclictest beside it")
    args = parser.parse_args(argv)
    console.setup("soak")
    cycle = DriveCycle(load_config(args.config).scenario.drive_cycle)
    duration = args.laps * cycle.lap_s if args.laps else args.minutes * 60.0
    report = soak(duration, args.out, args.faults, args.config, not args.no_baseline)
    (args.out / "soak.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    text = render(report)
    (args.out / "soak.md").write_text(text, encoding="utf-8")
    print(text)
    return 0 if all(held(report).values()) else 1


if __name__ == "__main__":
    sys.exit(main())
