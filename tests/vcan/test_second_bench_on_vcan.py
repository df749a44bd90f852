"""Another bench on vcan0, where SocketCAN echoes no frame to its sender (run inside
.ci/vcan-vm): a node's own heartbeat ID from another node, and before a node sends anything,
another run's traffic, each stop the node with one line (the host's tests make the same checks
on python-can's virtual bus)."""

from __future__ import annotations

import pytest
from canutils import VCAN_CHANNEL, open_bus, requires_vcan
from support import second_bench

from hevhil.canio.own_frames import ForeignBench

pytestmark = [pytest.mark.vcan, requires_vcan]

BUS_ARGV = ["-i", "socketcan", "-c", VCAN_CHANNEL]
RECV_S = 30.0  # a bound only: the VM is emulated and slow


@pytest.fixture
def other(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("HEVHIL_WARM_UP", "0")  # it would freeze and lock this test process
    bus = open_bus(VCAN_CHANNEL)
    yield bus
    bus.shutdown()


def test_a_plant_hearing_a_command_before_its_first_step_stops_on_vcan0(other) -> None:
    said = second_bench.plant_refuses_a_command_before_its_first_step(BUS_ARGV, other)
    assert "an ECU_Command before this plant sent its first step" in said
    assert "on socketcan vcan0" in said and said.endswith("(-c/--channel, e.g. a second vcan)")


def test_an_ecu_hearing_a_plant_before_its_first_heartbeat_stops_on_vcan0(other) -> None:
    said = second_bench.ecu_refuses_plant_frames_before_its_first_heartbeat(BUS_ARGV, other)
    assert "a PLANT_Speeds before this ECU announced itself" in said and "vcan0" in said


def test_a_plant_heartbeat_a_plant_did_not_send_stops_it_on_vcan0(other) -> None:
    plant = second_bench.started("PLANT", BUS_ARGV)
    try:
        second_bench.send(other, plant, "PLANT_Heartbeat")  # SocketCAN: no copy of our own
        with pytest.raises(ForeignBench, match=r"a PLANT_Heartbeat \(0x700\) this plant did "
                                               r"not send, from a second plant on socketcan"):
            plant.inbox.get(RECV_S)
    finally:
        plant.close()
