"""Percentiles and summaries of timing samples, in microseconds (pure, no clock)."""

from __future__ import annotations

import math
from collections.abc import Sequence

PERCENTILES = (50.0, 99.0, 99.9)


def percentile(ordered: Sequence[float], q: float) -> float:
    """Nearest-rank percentile of an already sorted sequence (q in 0..100); NaN when empty."""
    if not ordered:
        return math.nan
    rank = max(1, math.ceil(len(ordered) * q / 100.0))
    return float(ordered[min(rank, len(ordered)) - 1])


def summarise_ns(samples_ns: Sequence[int], period_ns: int | None = None) -> dict[str, float]:
    """n, p50/p99/p99.9/max in us and, with a period, overruns (late by a period or more)."""
    ordered = sorted(samples_ns)
    out: dict[str, float] = {"n": len(ordered)}
    for q in PERCENTILES:
        out[f"p{q:g}_us"] = percentile(ordered, q) / 1e3
    out["max_us"] = (ordered[-1] / 1e3) if ordered else math.nan
    if period_ns is not None:
        out["overruns"] = sum(1 for s in ordered if s >= period_ns)
    return out


def ratio(ours: float | None, baseline: float | None) -> float | None:
    """ours / baseline, None where the baseline is zero or missing."""
    if baseline is None or ours is None or not baseline or math.isnan(baseline):
        return None
    return ours / baseline
