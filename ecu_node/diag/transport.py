"""The UDS server on CAN: can-isotp endpoints over python-can, on a bus handle of their own.

`serve(bus, server, on_reset)` starts a `DiagEndpoint` and returns it:

- physical requests arrive on 0x7E0 and are answered on 0x7E8 (with ISO-TP flow control in
  both directions for long requests and answers);
- functional requests arrive on 0x7DF. ISO 15765-2 allows them only as single frames, so that
  stack listens and never sends; the answer goes out through the physical stack on 0x7E8,
  where the tester sends its flow control for a long answer (on 0x7E0).

The bus is the caller's, opened for this alone with the receive IDs SERVER_RECEIVE_IDS
(`hevhil.bus.open_bus(args, SERVER_RECEIVE_IDS)`), so diagnostic frames never queue in the
control loop's socket. A python-can Notifier reads it; each stack runs can-isotp's two threads;
one serving thread per stack passes a request to the server (under a lock, with the time from
`clock`), sends the answer, and after an ECUReset's answer has left calls `on_reset(type)`.
All of them are started from a thread that first puts itself on SCHED_OTHER, so on a node
that runs its loop on SCHED_FIFO the diagnostics run below the control loop, never beside it.
"""

from __future__ import annotations

import os
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import can

from ecu_node.diag.server import UdsServer
from hevhil.errors import HevhilError
from hevhil.uds.catalog import (
    FUNCTIONAL_REQUEST_ID,
    ISOTP_PARAMS,
    P2_STAR_SERVER_S,
    PHYSICAL_REQUEST_ID,
    RESPONSE_ID,
)

RECV_POLL_S = 0.05  # how soon a serving thread sees stop(); requests wake it at once
START_TIMEOUT_S = 5.0


class DiagUnavailable(HevhilError):
    """The UDS server's transport needs an optional dependency that is not installed."""


def import_isotp() -> Any:
    try:
        import isotp
    except ImportError as exc:
        raise DiagUnavailable(f"UDS over ISO-TP needs can-isotp ({exc.name} is missing): "
                              "pip install 'hevhil[diag]'") from None
    return isotp


def below_realtime() -> None:
    """Put the calling thread (and the threads it starts) on the normal scheduler."""
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (AttributeError, OSError):
        pass  # no real-time scheduling here, so nothing to leave


class DiagEndpoint:
    """ISO-TP server endpoint; `start()`, then `stop()` (or use it as a context manager)."""

    def __init__(self, bus: can.BusABC, server: UdsServer,
                 on_reset: Callable[[int], None] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._isotp = import_isotp()
        self.bus, self.server, self.on_reset, self.clock = bus, server, on_reset, clock
        self.requests: Counter[str] = Counter()  # by addressing: physical, functional
        self.errors: Counter[str] = Counter()  # ISO-TP errors and failed sends, by kind
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._ready = threading.Event()
        self._threads: list[threading.Thread] = []
        self._stacks: list[Any] = []
        self._notifier: can.Notifier | None = None
        self._failure: BaseException | None = None

    def start(self) -> DiagEndpoint:
        main = threading.Thread(target=self._main, name="uds-physical", daemon=True)
        self._threads.append(main)
        main.start()
        if not self._ready.wait(START_TIMEOUT_S) or self._failure is not None:
            self.stop()
            raise DiagUnavailable(f"the UDS server did not start: {self._failure}")
        return self

    def stop(self) -> None:
        self._stopping.set()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(RECV_POLL_S * 20)
        for stack in self._stacks:
            stack.stop()
        if self._notifier is not None:
            self._notifier.stop()

    def __enter__(self) -> DiagEndpoint:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _stack(self, rxid: int, **params: Any) -> Any:
        isotp = self._isotp
        address = isotp.Address(isotp.AddressingMode.Normal_11bits, rxid=rxid, txid=RESPONSE_ID)
        stack = isotp.NotifierBasedCanStack(self.bus, self._notifier, address=address,
                                            error_handler=self._on_error,
                                            params={**ISOTP_PARAMS, **params})
        stack.txfn = self._guarded(stack.txfn)
        stack.start()
        self._stacks.append(stack)
        return stack

    def _main(self) -> None:
        try:
            below_realtime()  # before any thread starts: they inherit the policy
            self._notifier = can.Notifier(self.bus, [], timeout=RECV_POLL_S)
            self.physical = self._stack(PHYSICAL_REQUEST_ID, blocking_send=True)
            functional = self._stack(FUNCTIONAL_REQUEST_ID, listen_mode=True)
            side = threading.Thread(target=self._serve, args=(functional, "functional"),
                                    name="uds-functional", daemon=True)
            self._threads.append(side)
            side.start()
        except Exception as exc:  # reported by start() in the caller's thread
            self._failure = exc
            self._ready.set()
            return
        self._ready.set()
        self._serve(self.physical, "physical")

    def _serve(self, stack: Any, addressing: str) -> None:
        functional = addressing == "functional"
        while not self._stopping.is_set():
            request = stack.recv(block=True, timeout=RECV_POLL_S)
            if request is None:
                continue
            self.requests[addressing] += 1
            with self._lock:
                response = self.server.handle(bytes(request), self.clock(), functional)
                reset = self.server.take_reset()
            if response is not None:
                self._send(response)
            if reset is not None and self.on_reset is not None:
                self.on_reset(reset)

    def _send(self, response: bytes) -> None:
        try:
            self.physical.send(response, send_timeout=P2_STAR_SERVER_S)
        except self._isotp.BlockingSendFailure as exc:  # the tester stopped listening
            self.errors[type(exc).__name__] += 1

    def _guarded(self, txfn: Callable[[Any], None]) -> Callable[[Any], None]:
        """can-isotp's frame sender, made to count a frame the bus refused: raised in
        can-isotp's own thread, the error would end that thread and the server with it."""
        def send(frame: Any) -> None:
            try:
                txfn(frame)
            except can.CanError as exc:
                self.errors[type(exc).__name__] += 1
        return send

    def _on_error(self, error: Exception) -> None:
        self.errors[type(error).__name__] += 1


def serve(bus: can.BusABC, server: UdsServer, on_reset: Callable[[int], None] | None = None,
          clock: Callable[[], float] = time.monotonic) -> DiagEndpoint:
    """Start answering `server`'s requests on `bus`; returns the running endpoint."""
    return DiagEndpoint(bus, server, on_reset, clock).start()
