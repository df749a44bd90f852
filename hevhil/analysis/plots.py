"""Figures in the manner of the paper's Figs. 10-13, from a run's trace (headless: Agg only).

The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317. Its Figs. 10-12 show, per case,
both machines' speeds and torques; Fig. 13 the three cases' jerks.

Per case, `case_figure` stacks five panels over the transition, the slip (the metrics' window)
and the 0.5 s after the lock (reported apart) shaded in each:
engine and motor (driven-plate) speeds [r/min]; the driven plate's speed below its trend from
before the slip (the paper's "driven plate speed was immediately reduced by about 89 r/min",
as hevhil.runtime.metrics measures it); engine, motor and clutch torques [Nm]; the clutch state; the
vehicle jerk [m/s^3] (hevhil.runtime.metrics.jerk, the filter the metrics use) with the comfort
limits. Engine and motor torques are the plant's actual ones when the trace has T_e / T_m columns,
else the ECU's requests, labelled as such. `jerk_figure` puts the three cases' jerks on one
plot. `replay_figure` shows, for `hevhil replay`, each signal that parted from its recording:
recorded against replayed, and the step where they part.

matplotlib is the `plot` extra; without it these functions raise a one-line PlotError.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hevhil.analysis.compare import Comparison
from hevhil.analysis.paper import CASE_NAMES
from hevhil.errors import HevhilError
from hevhil.runtime import metrics

if TYPE_CHECKING:  # matplotlib is the plot extra's: imported when a figure is drawn
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
MARGIN_BEFORE_S, MARGIN_AFTER_S = 1.5, 3.0
CLUTCH_STATES = ("UNLOCKED", "SLIPPING", "LOCKED")
CASE_COLOURS = {"I": "tab:red", "II": "tab:orange", "III": "tab:green"}
DPI = 110


class PlotError(HevhilError, RuntimeError):
    """The figures cannot be drawn (matplotlib is not installed)."""


def _figure(height_in: float) -> Figure:
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise PlotError("the figures need matplotlib: pip install 'hevhil[plot]'") from None
    return Figure(figsize=(10.0, height_in), layout="constrained")


def _window(t: np.ndarray, slip: tuple[float, float]) -> tuple[float, float]:
    start, end = slip
    if math.isnan(start):
        return float(t[0]), float(t[-1])
    return max(float(t[0]), start - MARGIN_BEFORE_S), min(float(t[-1]), end + MARGIN_AFTER_S)


def _shade(ax: Axes, slip: tuple[float, float], label: bool = True) -> None:
    """The slip (the metrics' window) and the after-lock window the metrics report apart."""
    if not math.isnan(slip[0]):
        ax.axvspan(*slip, color="tab:blue", alpha=0.12, label="slip (t1-t2)" if label else None)
        ax.axvspan(slip[1], slip[1] + metrics.AFTER_LOCK_S, color="tab:grey", alpha=0.1,
                   label="after the lock (reported apart)" if label else None)


def _torques(trace: Mapping[str, np.ndarray]) -> list[tuple[np.ndarray, str]]:
    engine = (trace["T_e"], "engine torque") if "T_e" in trace else \
        (trace["EngineTorqueReq"], "engine torque request (ECU)")
    motor = (trace["T_m"], "motor torque") if "T_m" in trace else \
        (trace["MotorTorqueReq"], "motor torque request (ECU)")
    return [engine, motor, (trace["T_c"], "clutch torque (transmitted)")]


def case_figure(trace: Mapping[str, np.ndarray], case: str, path: Path, source: str) -> Path:
    """Speeds, torques, clutch state and jerk of one case over its transition, as a PNG."""
    t = np.asarray(trace["t"], dtype=float)
    state = np.asarray(trace["clutch_state"]).astype(int)
    slip = metrics.slip_phase(t, state)
    fig = _figure(13.0)
    axes = fig.subplots(5, 1, sharex=True, height_ratios=(3, 2, 3, 1.3, 2.5))
    ax = axes[0]
    ax.plot(t, trace["w_e"] * RPM_PER_RAD_S, label="engine (driving plate) speed")
    ax.plot(t, trace["w_m"] * RPM_PER_RAD_S, label="motor (driven plate) speed")
    ax.set_ylabel("speed [r/min]")
    ax = axes[1]
    below = None if math.isnan(slip[0]) else metrics.below_trend(t, trace["w_m"], slip[0])
    if below is not None:
        shown = (t >= slip[0] - metrics.TREND_S) & (t <= slip[1])  # the trend means nothing later
        ax.plot(t[shown], -below[shown] * RPM_PER_RAD_S, color="tab:orange",
                label="driven plate speed minus its trend before the slip (to the lock)")
    ax.axhline(0.0, color="grey", linewidth=0.8)
    ax.set_ylabel("dip [r/min]")
    ax = axes[2]
    for values, label in _torques(trace):
        ax.plot(t, values, label=label)
    ax.set_ylabel("torque [Nm]")
    ax = axes[3]
    ax.step(t, state, where="post", color="black", label="clutch state")
    ax.set_yticks(range(len(CLUTCH_STATES)), CLUTCH_STATES)
    ax.set_ylim(-0.4, 2.4)
    ax.set_ylabel("clutch")
    ax = axes[4]
    jerk = metrics.jerk(t, np.asarray(trace["a"], dtype=float))
    ax.plot(t, jerk, color="tab:purple", label="vehicle jerk")
    low, high = _window(t, slip)
    _limits(ax, _peak(jerk[(t >= low) & (t <= high)]))
    ax.set_ylabel("jerk [m/s$^3$]")
    ax.set_xlabel("time [s]")
    for i, ax in enumerate(axes):
        _shade(ax, slip)
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # a short log may have nothing labelled to show
            ax.legend(loc="upper left", fontsize="small", ncols=2 if i != 3 else 1)
    axes[0].set_xlim(*_window(t, slip))
    fig.suptitle(f"Case {case} ({CASE_NAMES.get(case, case)}): EV to hybrid transition\n"
                 f"{source}; shaded: the slip (first contact to lock) and the "
                 f"{metrics.AFTER_LOCK_S:g} s after the lock", fontsize="medium")
    fig.savefig(path, dpi=DPI)
    return path


def _limits(ax: Axes, peak: float) -> None:
    """The comfort limits as +/- lines where they fall on the data's scale, else named in
    the legend as lying above it; head-room above the data for the legend."""
    top = 1.15 * max(peak, 1e-3)
    above = []
    for (name, limit), style in zip(metrics.COMFORT_LIMITS.items(), ("--", ":"), strict=True):
        if limit <= top:
            ax.axhline(limit, color="grey", linestyle=style,
                       label=f"comfort limit {limit:g} m/s$^3$ ({name})")
            ax.axhline(-limit, color="grey", linestyle=style)
        else:
            above.append(f"{limit:g} ({name})")
    if above:
        ax.plot([], [], " ", label=f"comfort limits {', '.join(above)} m/s$^3$: above this scale")
    ax.set_ylim(-top, 1.5 * top)


def _peak(values: np.ndarray) -> float:
    finite = np.abs(values[np.isfinite(values)])
    return float(finite.max()) if finite.size else 0.0


def jerk_figure(traces: Mapping[str, Mapping[str, np.ndarray]], path: Path,
                source: str) -> Path:
    """The jerk of every case together (the paper's Fig. 13), and below, on their own scale,
    all but the largest, which would otherwise be flat lines."""
    fig = _figure(8.0)
    axes = fig.subplots(2, 1, sharex=True)
    curves = []
    for case, trace in traces.items():
        t = np.asarray(trace["t"], dtype=float)
        slip = metrics.slip_phase(t, np.asarray(trace["clutch_state"]).astype(int))
        low, high = _window(t, slip)
        jerk = metrics.jerk(t, np.asarray(trace["a"], dtype=float))
        curves.append((case, t, jerk, slip, low, high, _peak(jerk[(t >= low) & (t <= high)])))
    largest = max(curves, key=lambda c: c[6])[0]
    for ax, shown in ((axes[0], curves), (axes[1], [c for c in curves if c[0] != largest])):
        for case, t, jerk, slip, _, _, _ in shown:
            ax.plot(t, jerk, color=CASE_COLOURS.get(case),
                    label=f"case {case} ({CASE_NAMES.get(case, case)})")
            if not math.isnan(slip[0]):
                ax.axvspan(*slip, color=CASE_COLOURS.get(case), alpha=0.08,
                           label=f"case {case} slip")
        _limits(ax, max((c[6] for c in shown), default=0.0))
        ax.set_ylabel("vehicle jerk [m/s$^3$]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize="small", ncols=2)
    axes[0].set_xlim(min(c[4] for c in curves), max(c[5] for c in curves))
    axes[1].set_xlabel("time [s]")
    axes[0].set_title(f"Vehicle jerk, all cases (below: without case {largest})\n{source}",
                      fontsize="medium")
    fig.savefig(path, dpi=DPI)
    return path


REPLAY_PANELS = 8  # signals in a replay's figure, at most (the first to part come first)


def replay_figure(comparison: Comparison, path: Path, source: str) -> Path:
    """Per signal that differs: recorded against replayed (left), and the difference beside
    the tolerance band (right), with the step where they part."""
    period = comparison.period_s
    differing = sorted(comparison.differing, key=lambda s: s.first_step or 0)[:REPLAY_PANELS]
    if not differing:
        raise PlotError(f"{path}: no signal differs from the recording: nothing to draw")
    fig = _figure(1.0 + 2.0 * len(differing))
    axes = fig.subplots(len(differing), 2, sharex=True, squeeze=False)
    for (ax, diff_ax), signal in zip(axes, differing, strict=True):
        t = signal.steps * period
        first = signal.first_step or 0
        unit = f" [{signal.unit}]" if signal.unit else ""
        ax.plot(t, signal.recorded, color="tab:blue", label="recorded")
        ax.plot(t, signal.replayed, color="tab:orange", linestyle="--", label="replayed")
        ax.set_ylabel(f"{signal.signal}{unit}")
        ax.set_title(signal.message, loc="left", fontsize="small")
        diff_ax.plot(t, signal.replayed - signal.recorded, color="tab:purple",
                     label="replayed - recorded")
        diff_ax.axhspan(-signal.tolerance, signal.tolerance, color="tab:green", alpha=0.15,
                        label=f"tolerance ({comparison.tolerance_steps:g} DBC step"
                              f"{'s' if comparison.tolerance_steps != 1 else ''})")
        diff_ax.set_ylabel(f"difference{unit}")
        for each in (ax, diff_ax):
            each.axvline(first * period, color="tab:red", linewidth=0.8,
                         label=f"parts at step {first} (t = {first * period:.3f} s)")
            each.grid(True, alpha=0.3)
            each.legend(loc="upper left", fontsize="small")
    for each in axes[-1]:
        each.set_xlabel("time [s]")
    more = len(comparison.differing) - len(differing)
    what = f"the {len(differing)} signals that differ" if len(differing) > 1 else \
        "the signal that differs"
    fig.suptitle(f"{source}: recorded against replayed, {what}"
                 + (f" first ({more} more not shown)" if more > 0 else ""), fontsize="medium")
    fig.savefig(path, dpi=DPI)
    return path
