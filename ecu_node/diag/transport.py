"""The UDS server on CAN: can-isotp's protocol logic over python-can, on a bus handle of its own.

A `DiagEndpoint` does no I/O of its own accord: each `poll()` reads what its bus handle holds,
runs can-isotp's state machines, answers up to `max_requests` requests and sends the answers.

- physical requests arrive on 0x7E0 and are answered on 0x7E8 (with ISO-TP flow control in
  both directions for long requests and answers);
- functional requests arrive on 0x7DF. ISO 15765-2 allows them only as single frames, so that
  stack listens and never sends; its answers go out through the physical stack on 0x7E8, where
  the tester sends its flow control for a long answer (on 0x7E0).

The bus is the caller's, opened for this alone with the receive IDs SERVER_RECEIVE_IDS
(`hevhil.canio.bus.open_bus(args, SERVER_RECEIVE_IDS)`), so diagnostic frames never queue in the
control loop's socket. Who calls `poll()` is the caller's choice:

- a real-time node calls it from its own loop after the step's command has left (no wait,
  one request: a bounded piece of work in the loop's slack), so no other thread competes with
  the loop for the interpreter lock. A first version ran can-isotp's threaded stacks (seven
  threads) on SCHED_OTHER beside a SCHED_FIFO loop: its overruns rose from 2-8 to 51-133 per
  15 s, the loop waiting for the lock while a preempted thread held it (README, Diagnostics);
- `serve(bus, server)` polls it from one thread of its own, for a process that has no loop to
  share it with (the tests, a stand-alone server).
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from typing import Any

import can

from ecu_node.diag.server import UdsServer
from hevhil.canio.inbox import count_error, is_junk
from hevhil.errors import HevhilError
from hevhil.protocol.uds.catalog import (
    FUNCTIONAL_REQUEST_ID,
    ISOTP_PARAMS,
    PHYSICAL_REQUEST_ID,
    RESPONSE_ID,
)

SERVE_WAIT_S = 0.05  # how long serve()'s thread waits for a frame; it sees stop() this soon


class DiagUnavailable(HevhilError):
    """The UDS server's transport needs an optional dependency that is not installed."""


def import_isotp() -> Any:
    try:
        import isotp
    except ImportError as exc:
        raise DiagUnavailable(f"UDS over ISO-TP needs can-isotp ({exc.name} is missing): "
                              "pip install 'hevhil[diag]'") from None
    return isotp


class DiagEndpoint:
    """ISO-TP server endpoint of `server` on `bus`, driven by `poll()`."""

    def __init__(self, bus: can.BusABC, server: UdsServer,
                 on_reset: Callable[[int], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, max_requests: int = 1) -> None:
        self._isotp = isotp = import_isotp()
        self.bus, self.server, self.on_reset, self.clock = bus, server, on_reset, clock
        self.max_requests = max_requests
        self.requests: Counter[str] = Counter()  # by addressing: physical, functional
        self.errors: Counter[str] = Counter()  # ISO-TP errors and refused sends, by kind
        self._inbox: dict[int, deque[Any]] = {PHYSICAL_REQUEST_ID: deque(),
                                              FUNCTIONAL_REQUEST_ID: deque()}
        self.physical = self._stack(isotp, PHYSICAL_REQUEST_ID, {})
        self.functional = self._stack(isotp, FUNCTIONAL_REQUEST_ID, {"listen_mode": True})

    def _stack(self, isotp: Any, rxid: int, params: dict[str, Any]) -> Any:
        inbox = self._inbox[rxid]
        address = isotp.Address(isotp.AddressingMode.Normal_11bits, rxid=rxid, txid=RESPONSE_ID)
        return isotp.TransportLayerLogic(
            rxfn=lambda timeout: inbox.popleft() if inbox else None, txfn=self._send_frame,
            address=address, error_handler=self._on_error, params={**ISOTP_PARAMS, **params})

    def poll(self, wait_s: float = 0.0) -> int:
        """Take the frames the bus holds (waiting up to `wait_s` for the first), run ISO-TP and
        answer up to `max_requests` requests; returns how many were answered."""
        self._read(wait_s)
        self.physical.process()
        self.functional.process()
        answered = 0
        for stack, addressing in ((self.physical, "physical"), (self.functional, "functional")):
            while answered < self.max_requests and (request := stack.recv()) is not None:
                answered += 1
                self._answer(bytes(request), addressing)
        return answered

    def _read(self, wait_s: float) -> None:
        frame = self._recv(wait_s)
        while frame is not None:
            inbox = self._inbox.get(frame.arbitration_id)
            if inbox is not None and not (frame.is_extended_id or frame.is_error_frame
                                          or frame.is_remote_frame):
                inbox.append(self._isotp.CanMessage(arbitration_id=frame.arbitration_id,
                                                    data=bytes(frame.data)))
            frame = self._recv(0.0)

    def _recv(self, wait_s: float) -> can.Message | None:
        """The next frame, or None; a reception error is counted and never reaches the loop
        that polls (a junk datagram on udp_multicast is skipped, a failing socket tried
        again at the next poll)."""
        while True:
            try:
                return self.bus.recv(wait_s)
            except can.CanError as exc:
                count_error(self.errors, exc)
                if not is_junk(exc):
                    return None
                wait_s = 0.0

    def _answer(self, request: bytes, addressing: str) -> None:
        self.requests[addressing] += 1
        response = self.server.handle(request, self.clock(), addressing == "functional")
        reset = self.server.take_reset()
        if response is not None:
            self.physical.send(response)
            self.physical.process(do_rx=False)  # out now: the whole of a single frame
        if reset is not None and self.on_reset is not None:
            self.on_reset(reset)  # after the answer left, as ISO 14229 orders it

    def _send_frame(self, frame: Any) -> None:
        try:
            self.bus.send(can.Message(arbitration_id=frame.arbitration_id, data=frame.data,
                                      is_extended_id=False))
        except can.CanError as exc:  # the tester asks again; the server goes on
            self.errors[type(exc).__name__] += 1

    def _on_error(self, error: Exception) -> None:
        self.errors[type(error).__name__] += 1


class Serving:
    """`endpoint` polled by a thread of its own until `stop()`."""

    def __init__(self, endpoint: DiagEndpoint) -> None:
        self.endpoint = endpoint
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name="uds-server", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stopping.is_set():
            self.endpoint.poll(SERVE_WAIT_S)

    def stop(self) -> None:
        self._stopping.set()
        self._thread.join(SERVE_WAIT_S * 40)


def serve(bus: can.BusABC, server: UdsServer, on_reset: Callable[[int], None] | None = None,
          clock: Callable[[], float] = time.monotonic) -> Serving:
    """Answer `server`'s requests on `bus` from a thread of its own; `.stop()` ends it."""
    return Serving(DiagEndpoint(bus, server, on_reset, clock, max_requests=16))
