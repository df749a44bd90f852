"""Fixtures of the diagnostics tests: a `link` on each bus backend, `fast_link` and
`shared_link` on `virtual`."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from uds_bench import Bench, Link, close_link, open_link

from hevhil.protocol.dbc import Dbc, load_dbc


@pytest.fixture(scope="session")
def dbc() -> Dbc:
    return load_dbc()


@pytest.fixture
def bench(dbc: Dbc) -> Bench:
    return Bench(dbc)


@pytest.fixture(params=["virtual", "udp_multicast"])
def link(request: pytest.FixtureRequest, bench: Bench) -> Iterator[Link]:
    opened = open_link(bench, request.param)
    yield opened
    close_link(opened)


@pytest.fixture
def fast_link(bench: Bench) -> Iterator[Link]:
    """The virtual bus only: for what the transport does not change."""
    opened = open_link(bench, "virtual")
    yield opened
    close_link(opened)


@pytest.fixture(scope="module")
def shared_link(dbc: Dbc) -> Iterator[Link]:
    """One virtual link for a module's requests that change nothing on the server."""
    opened = open_link(Bench(dbc), "virtual")
    yield opened
    close_link(opened)
