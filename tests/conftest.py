"""What every test shares: runs announce themselves in a folder of this session's own, so a
watch tool under test never follows another session's `hevhil run` on this host; and, once per
session before any test starts a node, the compiled kernels' cache warmed (hevhil.harness.warm).
A clean checkout compiles them here, once, instead of in the first node processes, whose start-up
would then run into their peers' time-outs."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from hevhil.canio import live_runs


@pytest.fixture(autouse=True, scope="session")
def _own_runs_dir(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    before = os.environ.get(live_runs.ENVIRONMENT)
    os.environ[live_runs.ENVIRONMENT] = str(tmp_path_factory.mktemp("runs"))
    yield
    if before is None:
        os.environ.pop(live_runs.ENVIRONMENT, None)
    else:
        os.environ[live_runs.ENVIRONMENT] = before


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    from hevhil.harness.warm import warm_up

    warm_up()
