"""The sweep's heat-map cells: the worst value per cell, axes in order, draws binned."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from hevhil.tools.sweep.report import BINS, MAX_LEVELS, cell_counts, cell_table


def test_each_cell_holds_the_worst_of_its_points_and_the_axes_ascend() -> None:
    frame = pd.DataFrame({"delay_ms": [20, 0, 0, 20, 0],
                          "inertia": [1.3, 0.7, 0.7, 0.7, 1.3],
                          "max_jerk": [9.0, 1.0, 4.0, 7.0, 2.0]})
    table = cell_table(frame, "delay_ms", "inertia", "max_jerk")
    assert list(table.columns) == [0, 20] and list(table.index) == [0.7, 1.3]
    assert table.loc[0.7, 0] == 4.0  # the worse of the two points in that cell
    assert table.loc[0.7, 20] == 7.0 and table.loc[1.3, 0] == 2.0 and table.loc[1.3, 20] == 9.0


def test_a_cell_without_a_point_is_empty_not_dropped() -> None:
    frame = pd.DataFrame({"x": [0, 1, 1], "y": [0, 0, 1], "m": [1.0, 2.0, 3.0]})
    table = cell_table(frame, "x", "y", "m")
    assert table.shape == (2, 2) and math.isnan(table.loc[1, 0])


def test_an_empty_cell_is_told_from_a_failed_one_by_its_count() -> None:
    frame = pd.DataFrame({"x": [0, 1, 1], "y": [0, 0, 1], "m": [1.0, math.nan, 3.0]})
    counts = cell_counts(frame, "x", "y")
    assert counts.loc[1, 0] == 0  # no point: drawn blank
    assert counts.loc[0, 1] == 1 and math.isnan(cell_table(frame, "x", "y", "m").loc[0, 1])


def test_random_draws_are_binned_into_a_few_levels() -> None:
    n = 4 * MAX_LEVELS
    frame = pd.DataFrame({"x": [i / n for i in range(n)], "y": [0.0] * n,
                          "m": [float(i) for i in range(n)]})
    table = cell_table(frame, "x", "y", "m")
    assert len(table.columns) == BINS  # more distinct values than MAX_LEVELS: bin centres
    assert list(table.columns) == sorted(table.columns)
    assert table.iloc[0, -1] == pytest.approx(n - 1)  # the last bin's worst is the last point
