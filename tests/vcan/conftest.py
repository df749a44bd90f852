"""Fixtures for tests marked `vcan`: they need a real SocketCAN vcan0 and can-utils.

This machine's kernel has no CAN, so outside the VM of `.ci/vcan-vm` every `vcan` test is
skipped with the reason `canutils.requires_vcan` gives. Inside the VM, `HEVHIL_REQUIRE_VCAN=1`
turns a missing vcan0 into an error, so a broken VM can never pass by skipping everything.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

import can
import pytest
from canutils import UNAVAILABLE, VCAN_CHANNEL, Candump, open_bus


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Inside the VM, a vcan0 that cannot be used is an error, not a skip of everything."""
    wanted = any(item.get_closest_marker("vcan") for item in items)
    if wanted and UNAVAILABLE is not None and os.environ.get("HEVHIL_REQUIRE_VCAN") == "1":
        raise pytest.UsageError(f"HEVHIL_REQUIRE_VCAN=1 but: {UNAVAILABLE}")


@pytest.fixture
def vcan_bus() -> Iterator[Callable[..., can.BusABC]]:
    """Factory of socketcan buses on vcan0; every bus it made is shut down after the test."""
    buses: list[can.BusABC] = []

    def make(**kwargs: object) -> can.BusABC:
        bus = open_bus(VCAN_CHANNEL, **kwargs)
        buses.append(bus)
        return bus

    yield make
    for bus in buses:
        bus.shutdown()


@pytest.fixture
def candump() -> Iterator[Callable[..., Candump]]:
    """Factory of running `candump -L vcan0` captures, stopped after the test."""
    dumps: list[Candump] = []

    def start(*filters: str) -> Candump:
        dump = Candump(VCAN_CHANNEL, filters).start()
        dumps.append(dump)
        return dump

    yield start
    for dump in dumps:
        dump.stop()
