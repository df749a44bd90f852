"""Frames only this node sends, heard on the bus: this node's own copies, or another bench.

Each node also receives its own heartbeat ID. On udp_multicast every frame a node sends comes
back to its own socket (multicast loopback); on SocketCAN it does not (no own-message echo).
A heartbeat on our ID that is not the copy of one we sent is another node of our kind on this
bus: a second plant, a second ECU, a bench of another run on the same port. Two benches on one
bus corrupt each other's runs (their steps, counters and commands interleave), so the node
says so in one line and stops (`ForeignBench`, a bus error: exit status 2).

Before a node sends anything it can also tell a run already on the bus by its traffic: the
plant by an ECU_Command answering a plant that is not it, the ECU by a plant's frames before
it announced itself (`another_bench` words both). The newcomer stops, and sends nothing that
would disturb the run already there.

A copy is recognised by its bytes: each frame sent is pending until its copy comes back. Two
nodes sending the very same bytes (the same counter, the same DBC) are still told apart: the
other's frame takes ours from the pending list, and our own copy then finds none.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping

import can

from hevhil.errors import BusError

PENDING = 8  # copies not back yet (one or two in flight at a heartbeat's 1 s cycle)


class ForeignBench(BusError):
    """A frame on an ID only this node sends, which this node did not send."""


class OwnFrames:
    """The IDs only this node sends (`ids`: frame ID -> message name), and their copies."""

    def __init__(self, ids: Mapping[int, str], echoes: bool, node: str, bus: str) -> None:
        self.ids, self.echoes, self.node, self.bus = dict(ids), echoes, node, bus
        self.pending: deque[bytes] = deque(maxlen=PENDING)

    def sent(self, msg: can.Message) -> None:
        """A frame this node is about to send."""
        if self.echoes and msg.arbitration_id in self.ids:
            self.pending.append(bytes(msg.data))

    def heard(self, msg: can.Message) -> None:
        """A frame on one of `ids`: our own copy, or ForeignBench."""
        data = bytes(msg.data)
        if self.echoes and data in self.pending:
            self.pending.remove(data)
            return
        name = self.ids[msg.arbitration_id]
        node = self.node.lower()
        raise another_bench(f"a {name} (0x{msg.arbitration_id:03X}) this {node} did not send, "
                            f"from a second {node}", self.bus)


def another_bench(evidence: str, bus: str, alternative: str = "") -> ForeignBench:
    """The one-line error of a node that finds another bench on its bus (`evidence`: what it
    heard), with what to do instead."""
    own_bus = ("hevhil run without bus flags takes a free port, or pass --bus-kwargs port=N"
               if bus.startswith("udp_multicast") else
               "a CAN channel each (-c/--channel, e.g. a second vcan)")
    return ForeignBench(f"another bench is on this bus: {evidence} on {bus}; stopping. Give "
                        f"each run a bus of its own: {own_bus}{alternative}")
