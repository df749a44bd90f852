"""The benchmark JSON as a Markdown table for the README (pure: dict in, text out)."""

from __future__ import annotations

import math
from typing import Any


def _f(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _machine(m: dict) -> list[str]:
    return [f"Machine: {m['cpu']}, {m['cores']} cores, kernel {m['kernel']}, Python "
            f"{m['python']}; load average (1/5/15 min) {m['load_start']} at the start, "
            f"{m['load_end']} at the end. Mode: {m['mode']}.", ""]


def _lateness(sec: dict) -> list[str]:
    lines = [f"### 1. Loop lateness at 1 ms ({_f(sec['seconds'])} s each; SCHED_FIFO "
             f"{sec['sched_fifo']}; cyclictest {sec['cyclictest']})", "",
             "| loop | policy | p50 us | p99 us | p99.9 us | max us | overruns | "
             "p99 / cyclictest | work p99 us |", "|---|---|---|---|---|---|---|---|---|"]
    for r in sec["rows"]:
        if "error" in r:
            lines.append(f"| {r['loop']} | {r['policy']} | error: {r['error']} |||||||")
            continue
        rat = r.get("ratio_to_cyclictest", {}).get("p99_us")
        lines.append(f"| {r['loop']} | {r['policy']} | {_f(r['p50_us'])} | {_f(r['p99_us'])} | "
                     f"{_f(r['p99.9_us'])} | {_f(r['max_us'])} | {r['overruns']} | "
                     f"{_f(rat) if r['loop'] != 'cyclictest' else '1'} | "
                     f"{_f(r.get('work_p99_us'))} |")
    return [*lines, ""]


def _realtime(rt: dict, bus: dict) -> list[str]:
    lines = ["### 2. Sensor-to-actuator on udp_multicast (realtime run, case III)", ""]
    if "probe" not in rt:
        return [*lines, f"run failed: {rt.get('error')}", ""]
    p = rt["probe"]
    a, u, lat = p["answer_arrived"], p["answer_used_by_loop"], p["plant_lateness"]
    lines += ["| PLANT_Speeds sent -> | p50 us | p99 us | max us | answered |",
              "|---|---|---|---|---|",
              f"| ECU_Command at the plant's socket | {_f(a['p50_us'])} | {_f(a['p99_us'])} | "
              f"{_f(a['max_us'])} | {p['answered']} / {p['speeds_sent']} |",
              f"| picked up by the plant's 1 ms loop | {_f(u['p50_us'])} | {_f(u['p99_us'])} | "
              f"{_f(u['max_us'])} | |", "",
              f"Plant loop over the bus: lateness p50 {_f(lat['p50_us'])} us, p99 "
              f"{_f(lat['p99_us'])} us, max {_f(lat['max_us'])} us, overruns {lat['overruns']} "
              f"of {lat['n']}.", ""]
    return lines


def _by_case(rows: list[dict]) -> dict[str, dict]:
    return {r["case"]: r for r in rows}


def _speed(speed: dict, lock: dict, sweep: dict, before: dict) -> list[str]:
    """Compiled beside the pure-Python code before it (the same run): `before`."""
    old_rows = _by_case(before.get("speed", {}).get("in_process", []))
    old_lock = before.get("lockstep", {})
    lines = ["### 3. Speed (multiple of real time; aims: in-process >= 100x, lockstep >= 10x)",
             "", "| run | simulated s | wall s | x real time | before x real time | "
             "speed-up |", "|---|---|---|---|---|---|"]
    for r in speed["in_process"]:
        old = old_rows.get(r["case"], {}).get("x_realtime")
        gain = r["x_realtime"] / old if old else None
        lines.append(f"| in-process case {r['case']} | {_f(r['simulated_s'])} | "
                     f"{_f(r['wall_s'])} | {_f(r['x_realtime'])} | {_f(old)} | {_f(gain)} |")
    if "x_realtime" in lock:
        old = old_lock.get("x_realtime")
        gain = lock["x_realtime"] / old if old else None
        lines.append(f"| lockstep udp_multicast (case III; loop only / with start-up) | "
                     f"{_f(lock['simulated_s'])} | {_f(lock['loop_wall_s'])} | "
                     f"{_f(lock['x_realtime'])} / {_f(lock['x_realtime_with_startup'])} | "
                     f"{_f(old)} / {_f(old_lock.get('x_realtime_with_startup'))} | "
                     f"{_f(gain)} |")
    else:
        lines.append(f"| lockstep | failed: {lock.get('error')} |||||")
    if "points_per_s" in sweep:
        lines.append(f"| sweep {sweep['plan']} ({sweep['runs']} runs) | "
                     f"{_f(sweep['scenario_s'])} | {_f(sweep['wall_s'])} | "
                     f"{_f(sweep['scenario_s_per_wall_s'])} ({_f(sweep['points_per_s'])} "
                     f"points/s) | | |")
    else:
        lines.append(f"| sweep | skipped: {sweep.get('skipped') or sweep.get('error')} |||||")
    if "error" in before:
        lines += ["", f"The run of the code before failed: {before['error']}"]
    elif "ref" in before:
        lines += ["", f"Before: the pure-Python code of git ref `{before['ref']}`, run from "
                      "its own tree in the same session."]
    old_ecu = _by_case(before.get("speed", {}).get("ecu_step", []))
    lines += ["", "| ECU step (aim: compute p99 < 20 us) | Ecu.step p50 / p99 us | kernel "
              "alone p50 / p99 us | before: Ecu.step p50 / p99 us | replay identical |",
              "|---|---|---|---|---|"]
    for r in speed["ecu_step"]:
        k, o = r.get("kernel", {}), old_ecu.get(r["case"], {})
        lines.append(f"| case {r['case']} | {_f(r['p50_us'])} / {_f(r['p99_us'])} | "
                     f"{_f(k.get('p50_us'))} / {_f(k.get('p99_us'))} | "
                     f"{_f(o.get('p50_us'))} / {_f(o.get('p99_us'))} | "
                     f"{r['replay_matches_run']} |")
    return [*lines, ""]


def _startup(sec: dict) -> list[str]:
    lines = [f"### 3b. Node start-up to the first frame (lockstep pair, case III, "
             f"{_f(sec.get('run_s'))} s run)", ""]
    if "rows" not in sec:
        return [*lines, f"not measured: {sec.get('error')}", ""]
    lines += ["| kernels | ECU first frame s | plant first frame s | first ECU_Command s |",
              "|---|---|---|---|"]
    for r in sec["rows"]:
        tail = f" (error: {r['error']})" if "error" in r else ""
        lines.append(f"| {r['variant']}{tail} | {_f(r.get('ecu_first_frame_s'))} | "
                     f"{_f(r.get('plant_first_frame_s'))} | {_f(r.get('first_command_s'))} |")
    return [*lines, ""]


def _codec(codec: dict) -> list[str]:
    lines = ["### 4. Codec per frame (us, best of 5 passes)", "",
             "| message | ours encode+E2E | cantools encode | ours decode+check | "
             "cantools decode |", "|---|---|---|---|---|"]
    for r in codec["rows"]:
        lines.append(f"| {r['message']} | {_f(r['ours_encode_e2e_us'])} | "
                     f"{_f(r['cantools_encode_us'])} | {_f(r['ours_decode_check_us'])} | "
                     f"{_f(r['cantools_decode_us'])} |")
    return [*lines, ""]


def _bus_and_memory(bus: dict, mem: dict) -> list[str]:
    s, m = bus["static"], bus["measured"]
    lines = ["### 5. Bus load (aim <= 40 %) and 6. peak RSS", "",
             "| bus load | frames/s | bit/s | load at 500 kbit/s |", "|---|---|---|---|",
             f"| DBC, worst-case stuffing | {_f(s['frames_per_s'], 4)} | "
             f"{_f(s['bits_per_s'], 4)} | {_f(s['load_pct'])} % |",
             f"| measured, realtime run, exact stuffing | {_f(m.get('frames_per_s'), 4)} | "
             f"{_f(m.get('bits_per_s'), 4)} | {_f(m.get('load_pct'))} % |", "",
             "| process | peak RSS MiB |", "|---|---|"]
    for name, value in mem.items():
        lines.append(f"| {name} | {_f(value)} |")
    return [*lines, ""]


def _dashboard(d: dict) -> list[str]:
    lines = ["### 7. Dashboard beside a realtime run (case III; off, on, off, on in one run)", ""]
    if "open" not in d:
        return [*lines, f"not measured: {d.get('skipped') or d.get('error')}", ""]
    o = d["open"]
    lines += ["| plant loop lateness | steps | p50 us | p99 us | p99.9 us | max us | overruns |",
              "|---|---|---|---|---|---|---|"]
    for name in ("off", "on"):
        lat = d[f"plant_lateness_{name}"]
        lines.append(f"| dashboard {name} | {lat['n']} | {_f(lat['p50_us'])} | "
                     f"{_f(lat['p99_us'])} | {_f(lat['p99.9_us'])} | {_f(lat['max_us'])} | "
                     f"{lat['overruns']} |")
    lines += ["", f"Phases of {_f(d['phase_s'])} s; p99 on / off {_f(d['p99_on_over_off'])}; "
              f"load average at the end {d.get('load_end')}.", "",
              "| while open | dashboard CPU | Chromium CPU | updates/s | frame to screen p50 / "
              "p99 / max ms | page KiB | bus frames/s |", "|---|---|---|---|---|---|---|",
              f"| mean of the on phases | {_f(o['dashboard_cpu_pct'])} % | "
              f"{_f(o['chromium_cpu_pct'])} % | {_f(o['updates_per_s'])} | "
              f"{_f(o['latency_p50_ms'])} / {_f(o['latency_p99_ms'])} / "
              f"{_f(o['latency_max_ms'])} | {_f(o['page_kib'])} | "
              f"{_f(o['bus_frames_per_s'], 4)} |", ""]
    return lines


def render(result: dict[str, Any]) -> str:
    lines = ["## Benchmarks", "", *_machine(result["machine"]),
             *_lateness(result["loop_lateness"]),
             *_realtime(result["realtime"], result["bus_load"]),
             *_speed(result["speed"], result["lockstep"], result["sweep"],
                     result.get("before", {})),
             *_startup(result.get("startup", {})),
             *_codec(result["codec"]), *_bus_and_memory(result["bus_load"], result["memory"]),
             *_dashboard(result.get("dashboard", {}))]
    return "\n".join(lines)
