"""The ISO-TP endpoint as a node runs it: polled from the node's loop (bounded work per call),
the Diagnostics bundle end to end, and a tester that vanishes in the middle of a long answer."""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import can
from uds_bench import TIMEOUT_S, Bench, UdsTester, bus_pair, live_values

from ecu_node.diag.diagnostics import Diagnostics, default_serial
from ecu_node.diag.fault_memory import FaultContext
from ecu_node.diag.transport import DiagEndpoint, serve
from hevhil.protocol.dbc import Dbc, load_dbc
from hevhil.protocol.uds.security import BENCH_DEFAULT, Secret, key_for

INITIAL = {"smc.k": 1.0, "smc.chi": 100.0, "smc.sigma": 0.5, "fuzzy_pi.kp_min": 0.0,
           "fuzzy_pi.kp_max": 39.0, "fuzzy_pi.ki_min": 0.0, "fuzzy_pi.ki_max": 225.0}
CONTROL_PERIOD_S = load_dbc().control_period_ns / 1e9  # the node polls once a control step


def _frame(data_hex: str) -> can.Message:
    data = bytes.fromhex(data_hex)
    return can.Message(arbitration_id=0x7E0, is_extended_id=False,
                       data=bytes([len(data)]) + data + b"\xcc" * (7 - len(data)))


def test_each_poll_answers_at_most_one_request(bench: Bench) -> None:
    server_bus, tester_bus = bus_pair("virtual")
    endpoint = DiagEndpoint(server_bus, bench.server)
    try:
        assert endpoint.poll() == 0  # nothing waiting: returns at once
        tester_bus.send(_frame("3E 00"))
        tester_bus.send(_frame("22 F1 86"))
        assert endpoint.poll() == 1
        assert bytes(tester_bus.recv(TIMEOUT_S).data[:3]) == bytes.fromhex("02 7E 00")
        assert tester_bus.recv(0) is None  # the second waits for the next step
        assert endpoint.poll() == 1
        assert bytes(tester_bus.recv(TIMEOUT_S).data[:5]) == bytes.fromhex("04 62 F1 86 01")
    finally:
        server_bus.shutdown()
        tester_bus.shutdown()


def _while_polling(poll: Callable[[float], Any], action: Callable[[], Any]) -> Any:
    """Run `action` (a tester) in a thread while this one plays the node's loop, which
    polls once per control period (bounded: TIMEOUT_S)."""
    with ThreadPoolExecutor(1) as pool:
        done = pool.submit(action)
        deadline = time.monotonic() + TIMEOUT_S
        while not done.done() and time.monotonic() < deadline:
            poll(CONTROL_PERIOD_S)
        return done.result(timeout=0)


def test_the_bundle_a_node_keeps_serves_from_its_loop(dbc: Dbc) -> None:
    applied: list[dict[str, float]] = []
    diag = Diagnostics.create(dbc, default_serial(), Secret(BENCH_DEFAULT, "default"), INITIAL,
                              lambda changes: applied.append(dict(changes)))
    server_bus, tester_bus = bus_pair("virtual")
    diag.attach(server_bus)
    assert diag.endpoint is not None
    tester = UdsTester(tester_bus)
    tester.client.set_config("security_algo",
                             lambda level, seed, params: key_for(BENCH_DEFAULT, seed))
    try:
        diag.live.publish(live_values())
        diag.memory.report(diag.memory.codes[0], True, FaultContext(1.0, 0, 0.0))

        def tester_session() -> dict[int, Any]:
            client = tester.client
            values = client.read_data_by_identifier(  # a 103-byte answer: FF, FC, 14 CFs
                [0xF195, 0xF18C, 0xFD00, 0xFD01, 0xFD02, 0xFD03, 0xFD04, 0xFD05, 0xFD06,
                 0xFD07, 0xFD10, 0xFD11, 0xFD20]).service_data.values
            client.change_session(3)
            client.unlock_security_access(1)
            client.write_data_by_identifier(0xFD21, 99_000)
            client.ecu_reset(1)
            return dict(values)

        values = _while_polling(diag.endpoint.poll, tester_session)
        assert values[0xFD02] == (3,) and values[0xF18C].rstrip() == default_serial()
        assert diag.calibration.apply_pending() == {} and applied == []  # the reset dropped it
        assert diag.reset_requested.is_set() and diag.reset_type == 1
        diag.restarted()  # the node rebuilt its ECU logic
        summary = diag.summary()
        assert summary["dtcs"] == {"U10B0-87": 0x6D}  # kept; not yet tested in the new cycle
        assert summary["answers"] == {"positive": 6}
    finally:
        tester.close()
        diag.stop()
        server_bus.shutdown()
        tester_bus.shutdown()


def test_a_tester_that_stops_in_a_long_answer_does_not_stop_the_server(bench: Bench) -> None:
    server_bus, tester_bus = bus_pair("virtual")
    serving = serve(server_bus, bench.server)
    try:
        # 22 F195 F18C asks for 45 bytes: a first frame that waits for flow control, never sent
        tester_bus.send(_frame("22 F1 95 F1 8C"))
        first = tester_bus.recv(TIMEOUT_S)
        assert first is not None and first.data[0] >> 4 == 1  # an ISO-TP first frame
        tester = UdsTester(tester_bus)  # a tester that does its part
        try:
            answer = tester.client.read_data_by_identifier(0xF186)
            assert answer.service_data.values[0xF186] == (1,)
        finally:
            tester.close()
        assert serving.endpoint.errors == {"FlowControlTimeoutError": 1}  # counted, gone past
    finally:
        serving.stop()
        server_bus.shutdown()
        tester_bus.shutdown()


def test_the_round_trip_benchmark_runs() -> None:
    from benchmarks.uds_roundtrip import measure

    lines = measure(20)
    assert [line.split(":")[0] for line in lines] == [
        "python-can frame echo", "UDS read, one DID", "UDS read, 13 DIDs (103 bytes)"]


class _Flaky(can.BusABC):
    """A bus handle whose datagrams are junk first (python-can could not unpack them), then a
    socket error, then `frames`."""

    def __init__(self, frames: list[can.Message]) -> None:
        self.frames, self.sent = frames, []
        self.errors: list[Exception] = []
        for cause in (ValueError("unpack"), ValueError("unpack"), OSError("down")):
            error = can.CanOperationError("failed to unpack")
            error.__cause__ = cause
            self.errors.append(error)
        super().__init__(channel=None)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.errors:
            raise self.errors.pop(0)
        return (self.frames.pop(0) if self.frames else None), False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append(msg)


def test_junk_and_a_failing_socket_are_counted_and_never_reach_the_loop(bench: Bench) -> None:
    bus = _Flaky([_frame("3E 00")])
    try:
        endpoint = DiagEndpoint(bus, bench.server)
        assert endpoint.poll() == 0  # two junk datagrams skipped, the socket error: next poll
        assert endpoint.errors == {"junk": 2, "bus_error": 1}
        assert endpoint.poll() == 1 and bytes(bus.sent[0].data[:3]) == bytes.fromhex("02 7E 00")
    finally:
        bus.shutdown()
