"""soak.md: a soak's checks, memory, frames per message and the laps, as Markdown tables."""

from __future__ import annotations

from typing import Any


def _n(value: Any, unit: str = "", digits: int = 0) -> str:
    return "-" if value is None else f"{value:.{digits}f}{unit}"


def _mib(kib: int | None) -> str:
    return "-" if not kib else f"{kib / 1024:.1f}"


def _checks(held: dict[str, bool]) -> list[str]:
    return ["| check | held |", "|---|---|",
            *(f"| {name} | {'yes' if ok else 'NO'} |" for name, ok in held.items())]


def _memory(memory: dict[str, Any]) -> list[str]:
    lines = ["| node | RSS at start (MiB) | after lap 1 | at the end | end - lap 1 |",
             "|---|---|---|---|---|"]
    for node, m in memory.items():
        grew = None if not m["end_kib"] or not m["after_lap_1_kib"] else \
            (m["end_kib"] - m["after_lap_1_kib"]) / 1024
        lines.append(f"| {node} | {_mib(m['start_kib'])} | {_mib(m['after_lap_1_kib'])} | "
                     f"{_mib(m['end_kib'])} | {_n(grew, ' MiB', 1)} |")
    return lines


def _frames(rows: list[dict[str, Any]]) -> list[str]:
    lines = ["| message | from | sent | received | dropped by the plan | missing | start/end "
             "bound | in the log | explained |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['message']} | {r['from']} | {r['sent']} | {r['received']} | "
                     f"{r['dropped_by_plan']} | {r['missing']} | {r['start_and_end_bound']} | "
                     f"{r['in_log']}{'' if r['log_matches'] else ' (!)'} | "
                     f"{'yes' if r['explained'] else 'NO'} |")
    return lines


def _lateness(figures: dict[str, Any] | None) -> str:
    if not figures:
        return "- | - | -"
    return (f"{figures['lateness_p99_us']:.0f} | {figures['lateness_max_us'] / 1e3:.1f} | "
            f"{figures['overruns']}")


def _laps(rows: list[dict[str, Any]]) -> list[str]:
    lines = ["| lap | plant p99 us | plant max ms | plant overruns | ECU p99 us | ECU max ms | "
             "ECU overruns | safe states plant / ECU | load | steal % | RSS plant / ECU MiB | "
             "back to EV at km/h |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        steal = None if r["steal"] is None else r["steal"] * 100
        lines.append(f"| {r['lap']} | {_lateness(r['plant'])} | {_lateness(r['ecu'])} | "
                     f"{r['plant_safe']} / {r['ecu_safe']} | {_n(r['load'], '', 2)} | "
                     f"{_n(steal, '', 2)} | {_mib(r['plant_rss_kib'])} / "
                     f"{_mib(r['ecu_rss_kib'])} | {_n(r['back_to_ev_kmh'], '', 2)} |")
    return lines


def render(report: dict[str, Any], held: dict[str, bool]) -> str:
    c, log = report["cyclictest"], report["log"]
    m = report["machine_start"]
    baseline = (f"cyclictest (same run, SCHED_FIFO {c.get('policy', '')}): p99 "
                f"{_n(c.get('p99_us'), ' us')}, max {_n(c.get('max_us'), ' us')}, overruns "
                f"{c.get('overruns', '-')}" if c.get("p99_us") is not None else
                f"cyclictest: {c.get('found') or c.get('error') or 'not run'}")
    plant, ecu = report["plant_timing"] or {}, report["ecu_timing"] or {}
    text = [f"# Soak: {report['minutes']:g} minutes, real time, the plan replayed every lap",
            "", f"`{' '.join(report['argv'])}`: exit status {report['exit_status']}", "",
            f"Machine: {m['cpu']}, {m['cores']} cores, Linux {m['kernel']}, Python "
            f"{m['python']}; load average at the start {m['loadavg_1_5_15']}, at the end "
            f"{report['loadavg_end']}. {baseline}.", "",
            f"Whole run: plant lateness p99 {_n(plant.get('lateness_p99_us'), ' us')}, max "
            f"{_n((plant.get('lateness_max_us') or 0) / 1e3, ' ms', 1)}, overruns "
            f"{plant.get('overruns')}; ECU response p99 {_n(ecu.get('lateness_p99_us'), ' us')},"
            f" max {_n((ecu.get('lateness_max_us') or 0) / 1e3, ' ms', 1)}, overruns "
            f"{ecu.get('overruns')}. Events: {report['events']}.", "",
            *_checks(held), "", *_memory(report["memory"]), "",
            f"The log, read end to end: {log['frames']} frames over {log['span_s']} s "
            f"({log['log']}).", "", *_frames(report["frames"]), "", *_laps(report["laps"]), ""]
    return "\n".join(text)
