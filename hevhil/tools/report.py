"""`hevhil report`: our Table 5 beside the paper's, as Markdown and JSON, with the figures.

The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317. The report holds its Table 5 and
ours, the ratios II/I and III/II of both, the observables its Section 4 reports, and, in
process, three sets of further runs: what separates case III from case II (each of the paper's
two novelties on its own on top of case II, and case III without GP-SMC's forward step or with
a classical RK4 for it); the delay compensation, not the paper's, on both motor laws; the
clutch torque measured instead of estimated.

By default the cases run in process (`hevhil.harness.simulate`, DBC-quantised, in parallel worker
processes, with a progress bar). `--from-log FILE ...` takes the traces from recorded frames
instead (`hevhil.analysis.logtrace`: any .log/.asc/.blf of a HIL run), the case read from the
frames' ECU_Status; a log holds no ablation. Into `--out DIR` (default `report/`) go table5.md,
table5.json, case_<N>.png per case and jerk_all_cases.png.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

from hevhil import __version__
from hevhil.analysis.logtrace import trace_from_frames
from hevhil.analysis.paper import (
    CASE_NAMES,
    METRIC_COLUMNS,
    OBSERVABLE_COLUMNS,
    OBSERVABLES,
    PAPER_RATIOS,
    TABLE5,
    TITLE,
    ratios,
)
from hevhil.canio.recording import read_log
from hevhil.config import Config, load_config
from hevhil.errors import HevhilError
from hevhil.protocol.dbc import Dbc, load_dbc
from hevhil.runtime import metrics
from hevhil.tools.simulate import no_slip_note

DEFAULT_OUT = Path("report")


class ReportError(HevhilError, ValueError):
    """The report cannot be made from what was given (a log without a usable run...)."""


@dataclass
class CaseResult:
    case: str
    metrics: dict
    trace: dict[str, np.ndarray]
    source: str


def add_report_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help="folder for table5.md/.json and the PNGs (default: %(default)s)")
    parser.add_argument("--from-log", type=Path, nargs="+", metavar="FILE",
                        help="recorded runs (.log/.asc/.blf) instead of running the cases")
    parser.add_argument("--config", type=Path, metavar="DIR",
                        help="folder with vehicle/scenario/controllers.yaml")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="simulated seconds per case (default: the scenario's duration_s)")
    parser.add_argument("--jobs", type=int, default=min(len(TABLE5), os.cpu_count() or 1),
                        metavar="N", help="cases simulated in parallel (default: %(default)s)")
    parser.add_argument("--no-ablations", action="store_true",
                        help="skip the two runs that take III's novelties one at a time")


def run_report(args: argparse.Namespace) -> int:
    config, dbc = load_config(args.config), load_dbc()
    cases = report_cases(dbc)
    ablations: list[CaseResult] = []
    if args.from_log:
        results = from_logs(args.from_log, config, dbc, cases)
    else:
        runs = simulate_cases(config, cases, args.duration, max(1, args.jobs),
                              ablations=not args.no_ablations)
        results, ablations = runs[:len(cases)], runs[len(cases):]
    written = write_report(results, args.out, dbc, ablations)
    from hevhil.tools.simulate import comparison_table

    console = Console()
    console.print(comparison_table([{"case": r.case, **r.metrics, "t_end_s": _t_end(r)}
                                    for r in results]))
    console.print("wrote " + ", ".join(str(p) for p in written))
    return 0


@dataclass(frozen=True)
class Run:
    """One in-process run: a case, or a variant of one (other laws, other controller settings).

    ``settings`` are ``(section, key, value)`` of controllers.yaml to change.
    """

    label: str
    case: str
    motor: str | None = None
    engine: str | None = None
    settings: tuple[tuple[str, str, object], ...] = ()


AFTER_LOCK_COLUMNS = (
    ("max_jerk_after_lock", "max jerk after the lock (m/s^3)"),
    ("max_velocity_error_after_lock_pct", "velocity error after the lock (%)"),
    ("max_velocity_error_abs_pct", "absolute velocity error over the slip (%)"),
)
COMPENSATED = (("delay_compensation", "enabled", True),)
MEASURED = (("clutch_torque", "source", "measured"),)
# (title, what the section says, the runs beside cases II and III)
VARIANTS = (
    ("What separates case III from case II",
     "Case II and case III share the surface (k, alpha, chi, sigma), the plant, the drive "
     "cycle, the clutch schedule and the EMS. Each of the paper's two novelties is added to "
     "case II on its own; then case III without GP-SMC's forward step (the law of Eq. 13 "
     "with Eq. 16's shaft at the measured state) and with a classical RK4 for the GP-RK4:",
     (Run("II + fuzzy-PI engine", "II", "smc", "fuzzy_pi"),
      Run("II + GP-SMC motor", "II", "gp_smc", "ems"),
      Run("III, GP-SMC at h = 0", "III", settings=(("gp_smc", "step_s", 0.0),)),
      Run("III, classical RK4", "III", settings=(("gp_smc", "scheme", "classical_rk4"),)))),
    ("Delay compensation (not the paper's), both motor laws alike",
     "The motor law evaluated where its own model puts the motor when a torque asked for now "
     "acts (2 ms period + 5 ms motor lag), under the torque in flight and the clutch torque's "
     "trend (delay_compensation.enabled):",
     (Run("II + delay compensation", "II", settings=COMPENSATED),
      Run("III + delay compensation", "III", settings=COMPENSATED))),
    ("Clutch torque: estimated from Eq. 3 (default) or measured",
     "The motor laws' T_c from the ECU's own clamp-force command (default) or the plant's "
     "ClutchTorque from the bus (clutch_torque.source: measured):",
     (Run("II, T_c measured", "II", settings=MEASURED),
      Run("III, T_c measured", "III", settings=MEASURED))),
)


VARIANT_EXTRA = {VARIANTS[2][0]: (("clutch_torque_error_rms_nm", "T_c error rms (Nm)"),
                                  ("clutch_torque_error_max_nm", "T_c error max (Nm)"))}


def report_cases(dbc: Dbc) -> tuple[str, ...]:
    """The DBC's cases, each of which the paper's Table 5 must have (the report compares)."""
    missing = [case for case in dbc.cases if case not in TABLE5]
    if missing:
        raise ReportError(f"{dbc.path}: case {missing[0]!r} of the Case value table is not in "
                          f"the paper's Table 5 ({', '.join(TABLE5)}): nothing to compare it with")
    return dbc.cases


def runs_to_make(cases: Sequence[str], ablations: bool) -> list[Run]:
    runs = [Run(case, case) for case in cases]
    return runs + ([run for _, _, variant in VARIANTS for run in variant] if ablations else [])


def run_config(config: Config, run: Run) -> Config:
    """``config`` with the run's controller settings changed."""
    controllers = config.controllers
    for name, key, value in run.settings:
        section = getattr(controllers, name).model_copy(update={key: value})
        controllers = controllers.model_copy(update={name: section})
    return replace(config, controllers=controllers)


def _simulate_run(config: Config, run: Run, duration_s: float | None) -> CaseResult:
    from ecu_node.ecu import TABLE_4, CaseSpec
    from hevhil.harness.simulate import simulate

    spec = None
    if run.motor is not None or run.engine is not None:
        base = TABLE_4[run.case]
        spec = CaseSpec(run.motor or base.motor, run.engine or base.engine)
    result = simulate(run_config(config, run), run.case, duration_s=duration_s, spec=spec)
    return CaseResult(run.label, result.metrics, result.trace, "in-process simulation")


def simulate_cases(config: Config, cases: Sequence[str], duration_s: float | None, jobs: int,
                   ablations: bool = False) -> list[CaseResult]:
    """The cases (and the ablations), `jobs` at a time, with a progress bar."""
    runs = runs_to_make(cases, ablations)
    columns = (SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
               TextColumn("{task.completed}/{task.total} runs"), TimeElapsedColumn())
    results: dict[str, CaseResult] = {}
    with Progress(*columns, transient=False) as progress:
        task = progress.add_task(f"simulating cases {', '.join(cases)}", total=len(runs))
        if jobs == 1:
            for run in runs:
                results[run.label] = _simulate_run(config, run, duration_s)
                progress.advance(task)
        else:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                futures = [pool.submit(_simulate_run, config, run, duration_s) for run in runs]
                for future in as_completed(futures):
                    result = future.result()
                    results[result.case] = result
                    progress.update(task, advance=1, description=f"{result.case} done")
    return [results[run.label] for run in runs]


def from_logs(paths: Sequence[Path], config: Config, dbc: Dbc,
              cases: Sequence[str]) -> list[CaseResult]:
    """One result per recorded run; each log must hold one case's transition."""
    results: dict[str, CaseResult] = {}
    for path in paths:
        rebuilt = trace_from_frames(read_log(path), dbc, config.scenario.drive_cycle)
        if not rebuilt.trace:
            raise ReportError(f"{path}: no PLANT_Speeds frame: not a log of a hevhil run")
        case = rebuilt.case or _sidecar_case(path)
        if case is None:
            raise ReportError(f"{path}: no ECU_Status frame and no case in {path}.json")
        if case in results:
            raise ReportError(f"{path}: a second log of case {case} "
                              f"(the first was {results[case].source})")
        filled = f", {rebuilt.rows_filled} lost 2 ms rows interpolated" \
            if rebuilt.rows_filled else ""
        results[case] = CaseResult(case, metrics.compute(rebuilt.trace), rebuilt.trace,
                                   f"{path.name}{filled}")
    return [results[case] for case in cases if case in results]


def _t_end(result: CaseResult) -> float | None:
    t = result.trace.get("t") if result.trace else None
    return float(t[-1]) if t is not None and len(t) else None


def _sidecar_case(path: Path) -> str | None:
    sidecar = path.with_name(path.name + ".json")
    try:
        return json.loads(sidecar.read_text(encoding="utf-8")).get("case")
    except (OSError, ValueError):
        return None


def write_report(results: Sequence[CaseResult], out: Path, dbc: Dbc,
                 ablations: Sequence[CaseResult] = ()) -> list[Path]:
    """table5.md, table5.json and the PNGs into `out`; returns the paths written."""
    from hevhil.analysis.plots import case_figure, jerk_figure

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"{out}: cannot create the report folder: {exc.strerror}") from None
    figures = [case_figure(r.trace, r.case, out / f"case_{r.case}.png", r.source)
               for r in results]
    sources = "; ".join(dict.fromkeys(r.source for r in results))
    figures.append(jerk_figure({r.case: r.trace for r in results},
                               out / "jerk_all_cases.png", sources))
    md, js = out / "table5.md", out / "table5.json"
    md.write_text(markdown(results, dbc, ablations), encoding="utf-8")
    js.write_text(json.dumps(_jsonable(as_json(results, figures, dbc, ablations)), indent=2)
                  + "\n", encoding="utf-8")
    return [md, js, *figures]


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    return [_row(head), "|" + "---|" * len(head), *(_row(r) for r in rows)]


def markdown(results: Sequence[CaseResult], dbc: Dbc,
             ablations: Sequence[CaseResult] = ()) -> str:
    """Table 5, the ratios, the observables and the ablations, ours beside the paper's."""
    head = ["case", "controller"]
    for _, title in METRIC_COLUMNS:
        head += [f"{title} hevhil", f"{title} paper"]
    head.append("slip phase (s) hevhil")
    rows = []
    for r in results:
        cells = [r.case, CASE_NAMES[r.case]]
        for key, _ in METRIC_COLUMNS:
            cells += [_fmt(r.metrics[key]), f"{TABLE5[r.case][key]:g}"]
        start, end = r.metrics["slip_start_s"], r.metrics["slip_end_s"]
        cells.append("n/a" if start != start else f"{start:.2f}-{end:.2f}")
        rows.append(cells)
    note = no_slip_note([{"case": r.case, **r.metrics, "t_end_s": _t_end(r)} for r in results])
    lines = ["# hevhil vs. the paper's Table 5", "", f"The paper: {TITLE}.", "",
             "## Table 5", "", *_table(head, rows), "", *([note, ""] if note else [])]
    ours = ratios({r.case: r.metrics for r in results})
    if ours:
        ratio_head = ["ratio", *(f"{title} hevhil / paper" for _, title in METRIC_COLUMNS)]
        ratio_rows = [[name, *(f"{_fmt(values[key], 2)} / {PAPER_RATIOS[name][key]:.2f}"
                               for key, _ in METRIC_COLUMNS)] for name, values in ours.items()]
        lines += ["## Ratios between the cases", "", *_table(ratio_head, ratio_rows), ""]
    obs_head = ["case", *(f"{title} hevhil / paper" for _, title in OBSERVABLE_COLUMNS)]
    obs_rows = [[r.case, *(f"{_fmt(r.metrics[key])} / {_paper(r.case, key)}"
                           for key, _ in OBSERVABLE_COLUMNS)] for r in results]
    lines += ["## The paper's other observables (its Section 4)", "",
              *_table(obs_head, obs_rows), ""]
    after_head = ["case", *(title for _, title in AFTER_LOCK_COLUMNS)]
    after_rows = [[r.case, *(_fmt(r.metrics.get(key, math.nan)) for key, _ in AFTER_LOCK_COLUMNS)]
                  for r in results]
    lines += ["## After the lock, and the absolute velocity error", "",
              "Not the slipping process: the jerk and the engagement's own velocity error over "
              f"the {metrics.AFTER_LOCK_S:g} s after t2 (the locked driveline's first swing; in "
              "II and III the ECU's hand-over to the EMS), and the absolute velocity error "
              "|e| / v_target over the slip:", "", *_table(after_head, after_rows), ""]
    lines += _variant_lines(results, ablations)
    limits = ", ".join(f"{v:g} m/s^3 ({k})" for k, v in metrics.COMFORT_LIMITS.items())
    sources = "; ".join(dict.fromkeys(r.source for r in results))
    lines += [f"Source: {sources}. hevhil {__version__}, "
              f"DBC hash 0x{dbc.hash32:08X}.",
              f"Comfort limits quoted by the paper: {limits}.",
              "The slip runs from the first slipping sample (t1) to the first lock that "
              f"holds {metrics.LOCK_HOLD_S:g} s (t2). Friction loss (Eq. 26): the integral of "
              "T_c (w_e - w_m) from t1 to t2. Jerk (Eq. 25): vehicle acceleration low-passed at "
              f"{metrics.JERK_CUTOFF_HZ:g} Hz (2nd-order Butterworth, zero phase), then "
              "differentiated; its largest from t1 to t2. Velocity error: the largest "
              "|e(t) - e(t1)| / v_target from t1 to t2, e = v - v_target (the error the "
              "engagement adds).", ""]
    return "\n".join(lines)


def _variant_lines(results: Sequence[CaseResult], ablations: Sequence[CaseResult]) -> list[str]:
    """One table per VARIANTS section: its runs beside cases II and III, changes against II."""
    by_label = {r.case: r for r in (*results, *ablations)}
    if not ablations or "II" not in by_label or "III" not in by_label:
        return []
    base = by_label["II"].metrics
    lines: list[str] = []
    for title, text, runs in VARIANTS:
        shown = ["II", *(run.label for run in runs if run.case == "II"), "III",
                 *(run.label for run in runs if run.case == "III")]
        columns = [*METRIC_COLUMNS, *(VARIANT_EXTRA.get(title, ()))]
        head = ["run", *(f"{name} (vs II)" for _, name in columns)]
        rows = [[label, *(f"{_fmt(by_label[label].metrics.get(key, math.nan))} "
                          f"({_change(by_label[label].metrics.get(key, math.nan), base[key])})"
                          for key, _ in columns)]
                for label in shown if label in by_label]
        lines += [f"## {title}", "", text, "", *_table(head, rows), ""]
    return lines


def _change(value: float, base: float) -> str:
    if base == 0 or value != value or base != base:
        return "n/a"
    return f"{100.0 * (value - base) / base:+.0f} %"


def _paper(case: str, key: str) -> str:
    value = OBSERVABLES.get(case, {}).get(key)
    return "-" if value is None else f"{value:g}"


def as_json(results: Sequence[CaseResult], figures: Sequence[Path], dbc: Dbc,
            ablations: Sequence[CaseResult] = ()) -> dict[str, Any]:
    return {"hevhil": __version__, "dbc_hash32": f"0x{dbc.hash32:08X}",
            "paper": TITLE, "columns": dict(METRIC_COLUMNS),
            "comfort_limits": metrics.COMFORT_LIMITS,
            "cases": {r.case: {"controller": CASE_NAMES[r.case], "source": r.source,
                               "hevhil": r.metrics, "paper": TABLE5[r.case],
                               "paper_observables": OBSERVABLES[r.case]} for r in results},
            "ratios": {"hevhil": ratios({r.case: r.metrics for r in results}),
                       "paper": PAPER_RATIOS},
            "ablations": {a.case: a.metrics for a in ablations},
            "figures": [p.name for p in figures]}


def _fmt(value: float, digits: int = 3) -> str:
    if value is None or value != value:
        return "n/a"
    return f"{value:.{digits}f}" if digits == 2 else f"{value:.3g}"


def _jsonable(value: object) -> object:
    from hevhil.runtime.nodes import jsonable  # NaN -> null, so the file is strict JSON

    return jsonable(value)
