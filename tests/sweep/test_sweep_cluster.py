"""The sweep on real Dask clusters gives exactly the serial results.

One test starts a LocalCluster of two worker processes (the command's default);
the other starts `dask scheduler` and `dask worker` as separate processes on
loopback and runs the command through --scheduler, as on a shared cluster.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pd = pytest.importorskip("pandas")

from hevhil.cli import main  # noqa: E402
from hevhil.harness.supervisor import Child, module_argv  # noqa: E402
from hevhil.tools.sweep import (  # noqa: E402
    batch_size,
    batches,
    open_client,
    run_on,
    run_serial,
)
from hevhil.tools.sweep.plan import Plan, Task, load_plan  # noqa: E402

SMOKE = Path(__file__).resolve().parents[2] / "sweeps" / "smoke.yaml"
READY_TIMEOUT_S = 120      # bounded wait for the scheduler and its worker (loaded CI boxes)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def plan() -> Plan:
    return load_plan(SMOKE)


@pytest.fixture(scope="module")
def serial(plan: Plan) -> list[dict]:
    return run_serial(plan)


def results(rows) -> list[dict]:
    """Rows without the timings (the only columns that may differ between runs)."""
    return [{k: v for k, v in row.items() if k not in ("wall_s", "cpu_s")} for row in rows]


def same(a: list[dict], b: list[dict]) -> bool:
    def key(v):
        return "nan" if isinstance(v, float) and math.isnan(v) else v
    return [{k: key(v) for k, v in row.items()} for row in a] == \
           [{k: key(v) for k, v in row.items()} for row in b]


def test_serial_reference_is_a_real_sweep(plan: Plan, serial: list[dict]) -> None:
    assert len(serial) == len(plan.points) * len(plan.cases) == 8
    assert all(row["error"] == "" for row in serial)
    assert all(math.isfinite(row["max_jerk"]) and row["slip_duration_s"] > 0 for row in serial)
    assert len({row["friction_loss_kj"] for row in serial}) == 8   # every point differs
    lossy = [row for row in serial if row["loss"] > 0]
    assert all(row["frames_dropped"] > 0 for row in lossy)
    assert {row["delay_applied_ms"] for row in serial} == {0.0, 6.0}


def test_local_cluster_of_two_workers_matches_serial(plan: Plan, serial: list[dict]) -> None:
    # one extra point whose plant has no parameters at all: it must fail alone
    broken = Task(len(plan.points), "II", {}, {}, plan.config.scenario, plan.seed)
    with open_client(None, 2) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        run = run_on(client, plan, tasks=[*plan.tasks(), broken])
    assert run.failed == 1 and run.batch == 2  # 9 tasks on 2 workers: batches of 2
    *rows, failed = run.rows
    assert same(results(rows), results(serial))
    assert failed["point"] == broken.index and failed["error"] == (
        "ConfigError: the plant's vehicle: vehicle: missing value")
    assert math.isnan(failed["max_jerk"]) and failed["comfort_germany"] is False
    rate = run.throughput()
    assert rate["runs"] == 9 and rate["scenario_s_per_wall_s"] > 0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def scheduler(tmp_path: Path) -> Iterator[str]:
    """`dask scheduler` + `dask worker` as their own processes; yields the address."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{free_port()}"
    scheduler = Child("dask scheduler", module_argv(
        "dask", "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
        "--no-dashboard"), log=tmp_path / "scheduler.log")
    worker = Child("dask worker", module_argv(
        "dask", "worker", address, "--nworkers", "1", "--nthreads", "1", "--host", "127.0.0.1",
        "--no-dashboard", "--local-directory", str(tmp_path / "dask")),
        log=tmp_path / "worker.log")
    try:
        # Client retries the connection until its timeout: the bounded readiness poll
        with Client(address, timeout=f"{READY_TIMEOUT_S}s") as client:
            client.wait_for_workers(1, timeout=READY_TIMEOUT_S)
        yield address
    finally:
        worker.stop(30)
        scheduler.stop(30)


def test_command_on_a_separately_started_scheduler(scheduler: str, tmp_path: Path,
                                                   serial: list[dict], capsys) -> None:
    out = tmp_path / "out"
    assert main(["sweep", "--plan", str(SMOKE), "--scheduler", scheduler, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"on {scheduler}" in printed and "(1 workers)" in printed
    rows = pd.read_csv(out / "results.csv").to_dict("records")
    for row in rows:   # an empty error cell reads back as NaN
        row["error"] = "" if pd.isna(row["error"]) else row["error"]
    assert same(results(rows), results(serial))
    parquet = pd.read_parquet(out / "results.parquet").to_dict("records")  # the same table
    assert same(results(parquet), results(serial))
    for figure in ("heatmaps.png", "comfort_share.png"):
        assert (out / figure).read_bytes()[:8] == PNG_MAGIC
    assert "points_per_s" in (out / "throughput.json").read_text()


def test_batches_of_points_give_the_serial_rows(plan: Plan, serial: list[dict]) -> None:
    with open_client(None, 2) as client:
        run = run_on(client, plan, batch=3)  # 8 points: batches of 3, 3 and 2
    assert run.batch == 3 and run.failed == 0
    assert same(results(run.rows), results(serial))


def test_the_batch_size_keeps_about_four_tasks_a_worker() -> None:
    assert [batch_size(n, 2) for n in (1, 8, 9, 10_000)] == [1, 1, 2, 1250]
    groups = batches(list(range(10)), 4)  # type: ignore[arg-type]
    assert groups == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
