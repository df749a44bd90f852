"""`hevhil sweep`: a plan's points run on a Dask cluster, with a progress bar.

Without --scheduler a LocalCluster of worker processes (one thread each: a run is
pure Python and holds the GIL) starts on this machine; with --scheduler the same
tasks go to an existing cluster whose workers have hevhil installed. The shared
configuration is scattered once; each task carries a batch of points (`--batch`, by
default about four tasks per worker), so a sweep of thousands of short points is not a
sweep of thousands of scheduler round trips. Results come
back as they finish (`as_completed`), are sorted by point and case, and go to
sweep_report for the table and the figures.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from hevhil.tools.sweep.plan import Plan, Task, load_plan
from hevhil.tools.sweep.run import failed_columns, input_columns, run_batch, run_task

BATCHES_PER_WORKER = 4


@dataclass(frozen=True)
class SweepRun:
    rows: list[dict]
    wall_s: float
    where: str            # the scheduler address the tasks ran on
    batch: int = 1        # points per worker task

    @property
    def failed(self) -> int:
        return sum(1 for row in self.rows if row["error"])

    def throughput(self) -> dict[str, float]:
        """Points per wall second and scenario-seconds simulated per wall second."""
        simulated = sum(row["scenario_s"] for row in self.rows)
        cpu = sum(row["cpu_s"] for row in self.rows)
        return {"runs": len(self.rows), "wall_s": self.wall_s, "batch": self.batch,
                "points_per_s": len(self.rows) / self.wall_s,
                "scenario_s_per_wall_s": simulated / self.wall_s,
                # per CPU-second of the workers: what a core does, whatever the neighbours do
                "worker_cpu_s": cpu, "scenario_s_per_cpu_s": simulated / cpu if cpu else 0.0}


def run_serial(plan: Plan) -> list[dict]:
    """Every task in this process, in order (the reference the cluster must match)."""
    return sorted((run_task(task, plan.config) for task in plan.tasks()), key=_order)


@contextlib.contextmanager
def open_client(scheduler: str | None, workers: int | None) -> Iterator:
    """A Client on the given scheduler, or on a LocalCluster started (and stopped) here."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    if not logging.getLogger().isEnabledFor(logging.DEBUG):  # -v shows Dask's own lines
        logging.getLogger("distributed").setLevel(logging.WARNING)
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


def batch_size(n_tasks: int, n_workers: int) -> int:
    """Points per worker task: about BATCHES_PER_WORKER tasks a worker, so the work stays
    balanced and the progress bar moves, while the scheduler sees few tasks."""
    return max(1, math.ceil(n_tasks / (max(1, n_workers) * BATCHES_PER_WORKER)))


def batches(tasks: Sequence[Task], size: int) -> list[list[Task]]:
    return [list(tasks[i:i + size]) for i in range(0, len(tasks), size)]


def run_on(client, plan: Plan, on_done: Callable[[dict], None] = lambda row: None,
           tasks: Sequence[Task] | None = None, batch: int | None = None) -> SweepRun:
    """Submit every task (default: the plan's) to `client` in batches of `batch` points
    (default: `batch_size`); gather rows as the batches finish."""
    from distributed import as_completed

    tasks = plan.tasks() if tasks is None else list(tasks)
    started = time.perf_counter()
    size = batch or batch_size(len(tasks), len(client.scheduler_info()["workers"]))
    groups = batches(tasks, size)
    config = client.scatter(plan.config, broadcast=True)
    futures = client.map(run_batch, groups, config=config, pure=False, retries=0)
    group_of = {future.key: group for future, group in zip(futures, groups, strict=True)}
    rows = []
    for future in as_completed(futures):
        for row in _rows(future, group_of[future.key]):
            rows.append(row)
            on_done(row)
        future.release()
    return SweepRun(sorted(rows, key=_order), time.perf_counter() - started,
                    client.scheduler.address, size)


def _rows(future, group: list[Task]) -> list[dict]:
    """The batch's own rows, or one per point naming what went wrong outside them (a lost
    worker: its whole batch)."""
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - a worker died or the task did not unpickle
        error = f"{type(exc).__name__}: {exc}".splitlines()[0]
        return [{**input_columns(task), **failed_columns(), "error": error, "wall_s": 0.0,
                 "cpu_s": 0.0} for task in group]


def _order(row: dict) -> tuple[int, str]:
    return row["point"], row["case"]


def run_with_progress(plan: Plan, scheduler: str | None, workers: int | None,
                      console: Console, batch: int | None = None) -> SweepRun:
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("failed {task.fields[failed]}"), TimeRemainingColumn())
    n = len(plan.cases) * len(plan.points)
    with open_client(scheduler, workers) as client, \
            Progress(*columns, console=console, transient=False) as progress:
        console.print(f"sweep {plan.source.name}: {len(plan.points)} points x "
                      f"{len(plan.cases)} cases on {client.scheduler.address} "
                      f"({len(client.scheduler_info()['workers'])} workers)")
        bar = progress.add_task("running", total=n, failed=0)
        failed = 0

        def tick(row: dict) -> None:
            nonlocal failed
            failed += bool(row["error"])
            progress.update(bar, advance=1, failed=failed)

        return run_on(client, plan, tick, batch=batch)


def run_sweep(args: argparse.Namespace) -> int:
    from hevhil.tools.sweep.report import summary_table, write_outputs

    console = Console()
    plan = load_plan(args.plan)
    out = Path(args.out) if args.out else Path(f"sweep-{plan.source.stem}")
    run = run_with_progress(plan, args.scheduler, args.workers, console, args.batch)
    written = write_outputs(plan, run.rows, run.throughput(), out)
    console.print(summary_table(plan, run.rows))
    rate = run.throughput()
    console.print(f"{rate['runs']} runs in {rate['wall_s']:.1f} s: {rate['points_per_s']:.3f} "
                  f"points/s, {rate['scenario_s_per_wall_s']:.2f} scenario-s per wall-s "
                  f"({rate['scenario_s_per_cpu_s']:.2f} per worker CPU-s; "
                  f"{run.batch} points a task)"
                  f"{f', {run.failed} failed' if run.failed else ''}")
    for path in written:
        console.print(f"wrote {path}")
    return 0


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text}")
    return value


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plan", required=True, metavar="FILE", help="sweep plan (YAML)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="existing Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    p.add_argument("--workers", type=_positive, metavar="N",
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: ./sweep-<plan name>)")
    p.add_argument("--batch", type=_positive, metavar="N",
                   help="points per worker task (default: about 4 tasks per worker)")

