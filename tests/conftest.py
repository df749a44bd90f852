"""Once per session, before any test starts a node: the compiled kernels' cache warmed
(hevhil.harness.warm). A clean checkout compiles them here, once, instead of in the first node
processes, whose start-up would then run into their peers' time-outs."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    from hevhil.harness.warm import warm_up

    warm_up()
