"""Another bench's traffic before a node sends anything, on any bus: the checks both the
host's tests (python-can's virtual bus) and the vcan VM's (SocketCAN, no echo) make."""

from __future__ import annotations

from collections.abc import Sequence

import can
import pytest

from ecu_node.node import EcuNode
from hevhil.canio.own_frames import ForeignBench
from hevhil.runtime.node_cli import node_parser
from hevhil.runtime.nodes import Started, start
from plant_node.node import PlantNode

PEER_TIMEOUT_S = 30.0  # a bound only: the frame is already queued


def started(node: str, bus_argv: Sequence[str]) -> Started:
    args = node_parser(f"{node.lower()}_node", "test").parse_args(
        [*bus_argv, "--clock", "realtime"])
    return start(args, node)


def send(other: can.BusABC, started_node: Started, message: str) -> None:
    frame_id = started_node.dbc.message(message).frame_id
    other.send(can.Message(arbitration_id=frame_id, data=bytes(8), is_extended_id=False))


def plant_refuses_a_command_before_its_first_step(bus_argv: Sequence[str],
                                                  other: can.BusABC) -> str:
    """An ECU_Command while the plant waits for its ECU: the plant stops, sending nothing."""
    plant = started("PLANT", bus_argv)
    try:
        send(other, plant, "ECU_Command")
        node = PlantNode(plant, PEER_TIMEOUT_S)
        with pytest.raises(ForeignBench) as raised:
            node.await_peer()
        assert node.tx.sent == {}  # nothing of ours reached the bus
    finally:
        plant.close()
    return str(raised.value)


def ecu_refuses_plant_frames_before_its_first_heartbeat(bus_argv: Sequence[str],
                                                        other: can.BusABC) -> str:
    """A plant's frame before the ECU announced itself: the ECU stops, sending nothing."""
    ecu = started("ECU", bus_argv)
    try:
        send(other, ecu, "PLANT_Speeds")
        node = EcuNode(ecu, "III", realtime=True, peer_timeout_s=PEER_TIMEOUT_S)
        with pytest.raises(ForeignBench) as raised:
            node.run(10)
        assert node.tx.sent == {}
    finally:
        ecu.close()
    return str(raised.value)
