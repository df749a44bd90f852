"""A sweep's results: the CSV table, the heat maps, the comfort shares, the summary.

Figures use matplotlib's object API on the Agg canvas (no pyplot, no display, no
global backend switch). Heat maps show the two main axes; where a plan has more
axes, or random draws that need binning, a cell shows the WORST value over the
points that fall in it, because a robustness study asks what can go wrong.
A failed point counts as not within a comfort limit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from rich.table import Table

from hevhil.runtime.metrics import COMFORT_LIMITS
from hevhil.tools.sweep.plan import Plan
from hevhil.tools.sweep.run import COMFORT_COLUMNS, METRIC_COLUMNS

HEATMAP_METRICS = (("max_jerk", "max jerk (m/s$^3$)"), ("friction_loss_kj", "friction loss (kJ)"))
MAX_LEVELS = 8      # more distinct values than this on an axis (random draws): bin them
BINS = 6


def to_frame(plan: Plan, rows: Sequence[dict]) -> pd.DataFrame:
    """One row per (point, case), columns in a fixed order: inputs, results, error."""
    columns = ["point", "case", *plan.axes, "delay_applied_ms", *METRIC_COLUMNS,
               *COMFORT_COLUMNS, "frames_sent", "frames_dropped", "scenario_s", "wall_s", "cpu_s",
               "error"]
    return pd.DataFrame(list(rows), columns=columns)


def write_outputs(plan: Plan, rows: Sequence[dict], throughput: dict, out: Path) -> list[Path]:
    """results.csv and results.parquet (the same table: Parquet keeps the types and reads
    back fast for sweeps of thousands of rows), heatmaps.png, comfort_share.png and
    throughput.json in `out`."""
    out.mkdir(parents=True, exist_ok=True)
    frame = to_frame(plan, rows)
    paths = [out / "results.csv", out / "results.parquet", out / "throughput.json"]
    frame.to_csv(paths[0], index=False)
    frame.to_parquet(paths[1], index=False)
    paths[2].write_text(json.dumps(throughput, indent=2) + "\n", encoding="utf-8")
    if len(plan.main_axes) == 2:
        paths.append(heatmaps(plan, frame, out / "heatmaps.png"))
    paths.append(comfort_share(plan, frame, out / "comfort_share.png"))
    return paths


def levels(values: pd.Series) -> pd.Series:
    """An axis as plotted: its own values, or bin centres for many distinct draws."""
    if values.nunique() <= MAX_LEVELS:
        return values
    bins = pd.cut(values, BINS)
    return bins.map(lambda b: round(b.mid, 3)).astype(float)


def cell_table(frame: pd.DataFrame, x: str, y: str, metric: str) -> pd.DataFrame:
    """The worst `metric` per (y, x) cell; rows y ascending, columns x ascending."""
    return _pivot(frame, x, y, metric, "max")


def cell_counts(frame: pd.DataFrame, x: str, y: str) -> pd.DataFrame:
    """How many points fall in each (y, x) cell (random draws can leave a cell empty)."""
    return _pivot(frame.assign(_n=1), x, y, "_n", "sum").fillna(0)


def _pivot(frame: pd.DataFrame, x: str, y: str, values: str, how: str) -> pd.DataFrame:
    cells = frame.assign(_x=levels(frame[x]), _y=levels(frame[y]))
    return cells.pivot_table(index="_y", columns="_x", values=values, aggfunc=how,
                             dropna=False).sort_index().sort_index(axis=1)


def heatmaps(plan: Plan, frame: pd.DataFrame, path: Path) -> Path:
    """Rows: max jerk, friction loss; columns: cases; one colour scale per row."""
    from matplotlib.figure import Figure

    x, y = plan.main_axes
    n = len(plan.cases)
    fig = Figure(figsize=(4.2 * n + 1.2, 7.0), layout="constrained")
    axes = np.atleast_2d(fig.subplots(2, n, squeeze=False))
    for r, (metric, label) in enumerate(HEATMAP_METRICS):
        tables = {case: cell_table(frame[frame["case"] == case], x, y, metric)
                  for case in plan.cases}
        counts = {case: cell_counts(frame[frame["case"] == case], x, y)
                  .reindex_like(tables[case]).fillna(0) for case in plan.cases}
        finite = np.concatenate([t.to_numpy().ravel() for t in tables.values()])
        finite = finite[np.isfinite(finite)]
        vmin, vmax = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
        image = None
        for c, case in enumerate(plan.cases):
            image = _draw_cells(axes[r, c], tables[case], counts[case], vmin, vmax,
                                metric == "max_jerk")
            axes[r, c].set(title=f"case {case}: {label}", xlabel=x, ylabel=y)
        assert image is not None  # a plan has at least one case
        fig.colorbar(image, ax=list(axes[r]), label=label)
    fig.suptitle(f"{plan.source.name}: worst value per cell\n"
                 f"(hatched: a point failed; blank: no point; white ring: above "
                 f"{COMFORT_LIMITS['germany']:g} m/s$^3$)")
    fig.savefig(path, dpi=110)
    return path


def _draw_cells(ax, table: pd.DataFrame, counts: pd.DataFrame, vmin: float, vmax: float,
                mark_comfort: bool):
    values, points = table.to_numpy(dtype=float), counts.to_numpy(dtype=float)
    image = ax.imshow(values, origin="lower", aspect="auto", cmap="viridis",
                      vmin=vmin, vmax=vmax)
    ax.set_xticks(range(values.shape[1]), [f"{v:g}" for v in table.columns])
    ax.set_yticks(range(values.shape[0]), [f"{v:g}" for v in table.index])
    for (i, j), value in np.ndenumerate(values):
        if not math.isfinite(value):
            if points[i, j]:  # points there, none with a result: failed; else just empty
                ax.add_patch(_failed_patch(i, j))
            continue
        light = value < vmin + 0.5 * (vmax - vmin)
        ax.text(j, i, f"{value:.3g}", ha="center", va="center", fontsize=8,
                color="white" if light else "black")
        if mark_comfort and value > COMFORT_LIMITS["germany"]:
            ax.add_patch(_ring(i, j))
    return image


def _failed_patch(i: int, j: int):
    from matplotlib.patches import Rectangle

    return Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="xx", edgecolor="red")


def _ring(i: int, j: int):
    from matplotlib.patches import Rectangle

    return Rectangle((j - 0.45, i - 0.45), 0.9, 0.9, fill=False, edgecolor="white", lw=1.2)


def comfort_share(plan: Plan, frame: pd.DataFrame, path: Path) -> Path:
    """Left: share within each comfort limit per case; right: the 10 m/s^3 share vs axis 1."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 4.0), layout="constrained")
    left, right = fig.subplots(1, 2)
    shares = comfort_shares(plan, frame)
    width = 0.8 / len(COMFORT_LIMITS)
    for k, (name, limit) in enumerate(COMFORT_LIMITS.items()):
        xs = np.arange(len(plan.cases)) + (k - 0.5 * (len(COMFORT_LIMITS) - 1)) * width
        heights = [100 * shares[case][name] for case in plan.cases]
        bars = left.bar(xs, heights, width, label=f"{name} ({limit:g} m/s$^3$)")
        left.bar_label(bars, fmt="%.0f%%", fontsize=8)
    left.set(xticks=range(len(plan.cases)), xticklabels=[f"case {c}" for c in plan.cases],
             ylabel="points within the limit (%)", ylim=(0, 110),
             title="share of points within the comfort limits")
    left.legend(loc="lower right", fontsize=8)
    axis = plan.axes[0]
    for case in plan.cases:
        rows = frame[frame["case"] == case]
        by_level = rows.groupby(levels(rows[axis]))["comfort_germany"].mean() * 100
        right.plot(by_level.index, by_level.to_numpy(), marker="o", label=f"case {case}")
    right.set(xlabel=axis, ylabel="within 10 m/s$^3$ (%)", ylim=(-5, 105),
              title=f"within 10 m/s$^3$ along {axis}")
    right.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    return path


def comfort_shares(plan: Plan, frame: pd.DataFrame) -> dict[str, dict[str, float]]:
    """Per case, the share of all its points whose max jerk held each limit."""
    shares = {}
    for case in plan.cases:
        rows = frame[frame["case"] == case]
        shares[case] = {name: float(rows[f"comfort_{name}"].astype(bool).mean())
                        for name in COMFORT_LIMITS}
    return shares


def summary_table(plan: Plan, rows: Sequence[dict]) -> Table:
    """Per case: runs, failures, comfort shares, median and worst max jerk, friction loss."""
    frame = to_frame(plan, rows)
    shares = comfort_shares(plan, frame)
    table = Table(title=f"sweep {plan.source.name}: {len(plan.points)} points per case")
    for title in ("case", "runs", "failed", "<=10", "<=17.64", "jerk med/max",
                  "W_f kJ med/max"):
        table.add_column(title, justify="right")
    for case in plan.cases:
        rows_c = frame[frame["case"] == case]
        jerk, loss = rows_c["max_jerk"], rows_c["friction_loss_kj"]
        table.add_row(case, str(len(rows_c)), str(int((rows_c["error"] != "").sum())),
                      f"{100 * shares[case]['germany']:.0f} %",
                      f"{100 * shares[case]['china']:.0f} %",
                      f"{jerk.median():.2f} / {jerk.max():.2f}",
                      f"{loss.median():.2f} / {loss.max():.2f}")
    return table
