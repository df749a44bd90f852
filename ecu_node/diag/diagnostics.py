"""What an ECU node keeps for diagnostics, built in one call; it outlives the ECU logic.

    diag = Diagnostics.create(dbc, serial, secret, initial, apply)
    diag.attach(diag_bus)           # a bus of its own: open_bus(args, SERVER_RECEIVE_IDS)
    # each control step, in the loop:
    diag.calibration.apply_pending()             # before the step: queued writes take effect
    diag.live.publish(LiveValues(...))           # after it: what 0x22 reads
    diag.poll()                                  # after the command left: one request at most
    diag.monitors.update(context, ...)           # the DTCs (every step, or at ECU_Status's rate)
    if diag.reset_requested.is_set(): ...        # 0x11: rebuild the ECU logic, then
    diag.restarted()                             # a new operation cycle
    diag.stop()

(`start_thread()` instead of the `poll()` calls serves from a thread of its own: for a
process without a real-time loop; see ecu_node.diag.transport.)

The fault memory, the security state and the session live here, not in the ECU logic, so an
ECUReset (which rebuilds the controllers) keeps the DTCs and the security lock-out.
"""

from __future__ import annotations

import os
import socket
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field

import can

from ecu_node.diag.calibration import Apply, Calibration
from ecu_node.diag.fault_memory import FaultMemory
from ecu_node.diag.live import LiveBoard
from ecu_node.diag.monitors import FaultMonitors
from ecu_node.diag.security import SecurityAccess
from ecu_node.diag.server import Identity, UdsServer
from ecu_node.diag.transport import DiagEndpoint, Serving
from hevhil.protocol.dbc import Dbc
from hevhil.protocol.uds.catalog import build_catalog
from hevhil.protocol.uds.dtcs import FAILED_MASK, dtc_text
from hevhil.protocol.uds.security import Secret


def default_serial() -> str:
    """The node's instance id: host and process, as F18C reports it (20 characters)."""
    pid = f"-{os.getpid()}"
    return socket.gethostname()[: 20 - len(pid)] + pid


@dataclass
class Diagnostics:
    server: UdsServer
    memory: FaultMemory
    monitors: FaultMonitors
    calibration: Calibration
    live: LiveBoard
    secret: Secret
    reset_requested: threading.Event = field(default_factory=threading.Event)
    reset_type: int | None = None
    endpoint: DiagEndpoint | None = None
    serving: Serving | None = None

    @classmethod
    def create(cls, dbc: Dbc, serial: str, secret: Secret, initial: Mapping[str, float],
               apply: Apply) -> Diagnostics:
        catalog = build_catalog(dbc)
        table = tuple(catalog.dtcs.values())
        memory = FaultMemory(table)
        calibration = Calibration(catalog.writable, initial, apply)
        live = LiveBoard()
        server = UdsServer(catalog, Identity.of(dbc, serial), live, memory, calibration,
                           SecurityAccess(secret.value))
        return cls(server, memory, FaultMonitors(memory, table), calibration, live, secret)

    def attach(self, bus: can.BusABC) -> None:
        """Serve on `bus` from `poll()`, called by the node's loop."""
        self.endpoint = DiagEndpoint(bus, self.server, on_reset=self._on_reset)

    def poll(self) -> int:
        """Answer at most one waiting request, without waiting (see DiagEndpoint.poll)."""
        return self.endpoint.poll() if self.endpoint is not None else 0

    def start_thread(self, bus: can.BusABC) -> None:
        """Serve on `bus` from a thread of its own instead."""
        self.attach(bus)
        assert self.endpoint is not None
        self.endpoint.max_requests = 16
        self.serving = Serving(self.endpoint)

    def stop(self) -> None:
        if self.serving is not None:
            self.serving.stop()

    def _on_reset(self, reset_type: int) -> None:
        """The diagnostic thread, after the ECUReset answer left: the loop does the rest."""
        self.reset_type = reset_type
        self.reset_requested.set()

    def restarted(self) -> None:
        """The node rebuilt its ECU logic after a reset: a new operation cycle begins."""
        self.reset_requested.clear()
        self.memory.new_operation_cycle()

    def summary(self) -> dict[str, object]:
        endpoint = self.endpoint
        return {"answers": dict(self.server.counts),
                "requests": dict(endpoint.requests) if endpoint else {},
                "transport_errors": dict(endpoint.errors) if endpoint else {},
                "calibration_writes_applied": self.calibration.applied,
                "dtcs": {dtc_text(code): status
                         for code, status in self.memory.matching(FAILED_MASK)}}
