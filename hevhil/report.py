"""`hevhil report`: our Table 5 beside the paper's, as Markdown and JSON, with the figures.

The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317. The report holds its Table 5 and
ours, the ratios II/I and III/II of both, the observables its Section 4 reports, and, in
process, what separates case III from case II: each of the paper's two novelties on its own
(case II with the fuzzy-PI engine; case II with the GP-SMC motor).

By default the cases run in process (`hevhil.simulate`, DBC-quantised, in parallel worker
processes, with a progress bar). `--from-log FILE ...` takes the traces from recorded frames
instead (`hevhil.logtrace`: any .log/.asc/.blf of a HIL run), the case read from the frames'
ECU_Status; a log holds no ablation. Into `--out DIR` (default `report/`) go table5.md,
table5.json, case_<N>.png per case and jerk_all_cases.png.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

from hevhil import __version__, metrics
from hevhil.config import Config, load_config
from hevhil.dbc import load_dbc
from hevhil.errors import HevhilError
from hevhil.logtrace import trace_from_frames
from hevhil.paper import (
    CASE_NAMES,
    METRIC_COLUMNS,
    OBSERVABLE_COLUMNS,
    OBSERVABLES,
    PAPER_RATIOS,
    TABLE5,
    TITLE,
    ratios,
)
from hevhil.recording import read_log

CASES = ("I", "II", "III")
DEFAULT_OUT = Path("report")
# Each novelty alone on top of case II: (label, case on the bus, motor law, engine law)
ABLATIONS = (
    ("II + fuzzy-PI engine", "II", "smc", "fuzzy_pi"),
    ("II + GP-SMC motor", "II", "gp_smc", "ems"),
)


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
    parser.add_argument("--jobs", type=int, default=min(len(CASES), os.cpu_count() or 1),
                        metavar="N", help="cases simulated in parallel (default: %(default)s)")
    parser.add_argument("--no-ablations", action="store_true",
                        help="skip the two runs that take III's novelties one at a time")


def run_report(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    ablations: list[CaseResult] = []
    if args.from_log:
        results = from_logs(args.from_log, config)
    else:
        runs = simulate_cases(config, args.duration, max(1, args.jobs),
                              ablations=not args.no_ablations)
        results, ablations = runs[:len(CASES)], runs[len(CASES):]
    written = write_report(results, args.out, ablations)
    from hevhil.cli import comparison_table

    console = Console()
    console.print(comparison_table([{"case": r.case, **r.metrics} for r in results]))
    console.print("wrote " + ", ".join(str(p) for p in written))
    return 0


@dataclass(frozen=True)
class Run:
    """One in-process run: a case, or an ablation (a case label with other laws)."""

    label: str
    case: str
    motor: str | None = None
    engine: str | None = None


def runs_to_make(ablations: bool) -> list[Run]:
    cases = [Run(case, case) for case in CASES]
    return cases + ([Run(*a) for a in ABLATIONS] if ablations else [])


def _simulate_run(config: Config, run: Run, duration_s: float | None) -> CaseResult:
    from ecu_node.ecu import CaseSpec
    from hevhil.simulate import simulate

    spec = None if run.motor is None else CaseSpec(run.motor, run.engine or "ems")
    result = simulate(config, run.case, duration_s=duration_s, spec=spec)
    return CaseResult(run.label, result.metrics, result.trace, "in-process simulation")


def simulate_cases(config: Config, duration_s: float | None, jobs: int,
                   ablations: bool = False) -> list[CaseResult]:
    """The three cases (and the ablations), `jobs` at a time, with a progress bar."""
    runs = runs_to_make(ablations)
    columns = (SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
               TextColumn("{task.completed}/{task.total} runs"), TimeElapsedColumn())
    results: dict[str, CaseResult] = {}
    with Progress(*columns, transient=False) as progress:
        task = progress.add_task("simulating cases I, II, III", total=len(runs))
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


def from_logs(paths: Sequence[Path], config: Config) -> list[CaseResult]:
    """One result per recorded run; each log must hold one case's transition."""
    dbc = load_dbc()
    results: dict[str, CaseResult] = {}
    for path in paths:
        rebuilt = trace_from_frames(read_log(path), dbc, config.scenario["drive_cycle"])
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
    return [results[case] for case in CASES if case in results]


def _sidecar_case(path: Path) -> str | None:
    sidecar = path.with_name(path.name + ".json")
    try:
        return json.loads(sidecar.read_text(encoding="utf-8")).get("case")
    except (OSError, ValueError):
        return None


def write_report(results: Sequence[CaseResult], out: Path,
                 ablations: Sequence[CaseResult] = ()) -> list[Path]:
    """table5.md, table5.json and the PNGs into `out`; returns the paths written."""
    from hevhil.plots import case_figure, jerk_figure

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
    md.write_text(markdown(results, ablations), encoding="utf-8")
    js.write_text(json.dumps(_jsonable(as_json(results, figures, ablations)), indent=2) + "\n",
                  encoding="utf-8")
    return [md, js, *figures]


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    return [_row(head), "|" + "---|" * len(head), *(_row(r) for r in rows)]


def markdown(results: Sequence[CaseResult], ablations: Sequence[CaseResult] = ()) -> str:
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
        cells.append(f"{r.metrics['slip_start_s']:.2f}-{r.metrics['slip_end_s']:.2f}")
        rows.append(cells)
    lines = ["# hevhil vs. the paper's Table 5", "", f"The paper: {TITLE}.", "",
             "## Table 5", "", *_table(head, rows), ""]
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
    lines += _ablation_lines(results, ablations)
    limits = ", ".join(f"{v:g} m/s^3 ({k})" for k, v in metrics.COMFORT_LIMITS.items())
    sources = "; ".join(dict.fromkeys(r.source for r in results))
    lines += [f"Source: {sources}. hevhil {__version__}, "
              f"DBC hash 0x{load_dbc().hash32:08X}.",
              f"Comfort limits quoted by the paper: {limits}.",
              "The engagement runs from the first slipping sample (t1) to the first lock that "
              f"holds {metrics.LOCK_HOLD_S:g} s (t2). Friction loss (Eq. 26): the integral of "
              "T_c (w_e - w_m) from t1 to t2. Jerk (Eq. 25): vehicle acceleration low-passed at "
              f"{metrics.JERK_CUTOFF_HZ:g} Hz (2nd-order Butterworth, zero phase), then "
              "differentiated; jerk and velocity error are the largest from t1 to "
              f"t2 + {metrics.SETTLE_S:g} s.", ""]
    return "\n".join(lines)


def _ablation_lines(results: Sequence[CaseResult], ablations: Sequence[CaseResult]) -> list[str]:
    by_label = {r.case: r for r in results}
    if not ablations or "II" not in by_label or "III" not in by_label:
        return []
    base = by_label["II"].metrics
    runs = [("II", "SMC", "EMS", by_label["II"])]
    runs += [(a.case, *_laws(a.case), a) for a in ablations]
    runs.append(("III", "GP-SMC", "fuzzy-PI", by_label["III"]))
    head = ["run", "motor", "engine",
            *(f"{title} (vs II)" for _, title in METRIC_COLUMNS)]
    rows = [[label, motor, engine,
             *(f"{_fmt(r.metrics[key])} ({_change(r.metrics[key], base[key])})"
               for key, _ in METRIC_COLUMNS)] for label, motor, engine, r in runs]
    return ["## What separates case III from case II", "",
            "Case II and case III share the surface (k, alpha, chi, sigma), the plant, the "
            "drive cycle, the clutch schedule and the EMS; each of the paper's two novelties "
            "is added to case II on its own:", "", *_table(head, rows), ""]


def _laws(label: str) -> tuple[str, str]:
    for name, _, motor, engine in ABLATIONS:
        if name == label:
            return ({"smc": "SMC", "gp_smc": "GP-SMC"}[motor],
                    {"ems": "EMS", "fuzzy_pi": "fuzzy-PI"}[engine])
    return "?", "?"


def _change(value: float, base: float) -> str:
    if base == 0 or value != value or base != base:
        return "n/a"
    return f"{100.0 * (value - base) / base:+.0f} %"


def _paper(case: str, key: str) -> str:
    value = OBSERVABLES.get(case, {}).get(key)
    return "-" if value is None else f"{value:g}"


def as_json(results: Sequence[CaseResult], figures: Sequence[Path],
            ablations: Sequence[CaseResult] = ()) -> dict:
    return {"hevhil": __version__, "dbc_hash32": f"0x{load_dbc().hash32:08X}",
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
    from hevhil.nodes import jsonable  # NaN -> null, so the file is strict JSON

    return jsonable(value)
