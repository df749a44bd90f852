"""One sweep point on a worker: the in-process run behind a faulty link, as a table row.

This module is what Dask ships to the workers, so it stays small and imports only what
a run needs. `run_task` never raises: a point that fails becomes a row with its error
text and no metrics, and the sweep goes on.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

from hevhil.config import Config
from hevhil.harness.faultlink import FaultLink
from hevhil.tools.sweep.plan import Task

METRIC_COLUMNS = ("friction_loss_kj", "max_jerk", "max_velocity_error_pct",
                  "slip_start_s", "slip_end_s", "slip_duration_s")
COMFORT_COLUMNS = ("comfort_germany", "comfort_china")   # max jerk within 10 / 17.64 m/s^3


def run_task(task: Task, config: Config) -> dict:
    """Simulate one (point, case) and return its row; failures are rows too."""
    row = input_columns(task)
    started, cpu_started = time.perf_counter(), time.process_time()
    try:
        row.update(_simulate(task, config))
        row["error"] = ""
    except Exception as exc:  # noqa: BLE001 - one bad point must not end a sweep of thousands
        row.update(failed_columns())
        row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    # CPU time too: on a shared machine the wall time says more about the neighbours
    row["wall_s"] = time.perf_counter() - started
    row["cpu_s"] = time.process_time() - cpu_started
    return row


def run_batch(tasks: list[Task], config: Config) -> list[dict]:
    """Several points in one worker task, so the scheduler's cost per task is paid once per
    batch, not once per point (a point is a few seconds now, much less once compiled)."""
    return [run_task(task, config) for task in tasks]


def input_columns(task: Task) -> dict:
    return {"point": task.index, "case": task.case, **task.values}


def failed_columns() -> dict:
    """The output columns of a point that produced no result."""
    return {"delay_applied_ms": math.nan, **dict.fromkeys(METRIC_COLUMNS, math.nan),
            **dict.fromkeys(COMFORT_COLUMNS, False), "frames_sent": 0, "frames_dropped": 0,
            "scenario_s": 0.0}


def _simulate(task: Task, config: Config) -> dict:
    from hevhil.harness.simulate import simulate

    link = FaultLink.from_default_dbc(delay_ms=task.values.get("delay_ms", 0.0),
                                      loss=task.values.get("loss", 0.0),
                                      seed=(task.seed, task.index))
    # the ECU keeps config.vehicle (nominal); only the plant gets the point's parameters
    point_config = replace(config, scenario=task.scenario)
    result = simulate(point_config, task.case, link=link, plant_vehicle=task.plant_vehicle)
    m = result.metrics
    return {"delay_applied_ms": link.applied_delay_ms,
            **{name: float(m[name]) for name in METRIC_COLUMNS},
            "comfort_germany": bool(m["within_comfort"]["germany"]),
            "comfort_china": bool(m["within_comfort"]["china"]),
            **link.counts(), "scenario_s": float(result.trace["t"][-1])}
