"""What every test shares: runs announce themselves in a folder of this session's own, so a
watch tool under test never follows another session's `hevhil run` on this host."""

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
