"""The ISO-TP endpoint as a node runs it: the Diagnostics bundle end to end, a tester that
vanishes in the middle of a long answer, and threads that stay below a real-time loop."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import can
import pytest
from uds_bench import TIMEOUT_S, UdsTester, bus_pair, live_values

from ecu_node.diag.diagnostics import Diagnostics, default_serial
from ecu_node.diag.fault_memory import FaultContext
from hevhil.dbc import Dbc
from hevhil.uds.security import BENCH_DEFAULT, Secret

INITIAL = {"smc.k": 1.0, "smc.chi": 100.0, "smc.sigma": 0.5, "fuzzy_pi.kp_min": 0.0,
           "fuzzy_pi.kp_max": 39.0, "fuzzy_pi.ki_min": 0.0, "fuzzy_pi.ki_max": 225.0}


def test_the_bundle_a_node_keeps_serves_resets_and_reports(dbc: Dbc) -> None:
    applied: list[dict[str, float]] = []
    diag = Diagnostics.create(dbc, default_serial(), Secret(BENCH_DEFAULT, "default"), INITIAL,
                              lambda changes: applied.append(dict(changes)))
    server_bus, tester_bus = bus_pair("virtual")
    diag.start(server_bus)
    tester = UdsTester(tester_bus)
    try:
        diag.live.publish(live_values())
        code = diag.memory.codes[0]
        diag.memory.report(code, True, FaultContext(1.0, 0, 0.0))
        assert tester.client.ecu_reset(1).positive
        assert diag.reset_requested.wait(TIMEOUT_S) and diag.reset_type == 1
        diag.restarted()  # the node rebuilt its ECU logic
        assert not diag.reset_requested.is_set()
        summary = diag.summary()
        assert summary["dtcs"] == {"U10B0-87": 0x6D}  # kept; not yet tested in the new cycle
        assert summary["answers"] == {"positive": 1} and summary["requests"] == {"physical": 1}
        assert len(default_serial()) <= 20
    finally:
        tester.close()
        diag.stop()
        server_bus.shutdown()
        tester_bus.shutdown()


def test_a_tester_that_stops_in_a_long_answer_does_not_stop_the_server(bench) -> None:
    from ecu_node.diag.transport import serve

    server_bus, tester_bus = bus_pair("virtual")
    endpoint = serve(server_bus, bench.server)
    try:
        # 22 F195 F18C asks for 45 bytes: a first frame that waits for flow control, never sent
        tester_bus.send(can.Message(arbitration_id=0x7E0, is_extended_id=False,
                                    data=bytes.fromhex("05 22 F1 95 F1 8C CC CC")))
        first = tester_bus.recv(TIMEOUT_S)
        assert first is not None and first.data[0] >> 4 == 1  # an ISO-TP first frame
        tester = UdsTester(tester_bus)  # a tester that does its part
        try:
            answer = tester.client.read_data_by_identifier(0xF186)  # after the FC timeout
            assert answer.service_data.values[0xF186] == (1,)
        finally:
            tester.close()
        assert endpoint.errors  # the abandoned answer is counted
    finally:
        endpoint.stop()
        server_bus.shutdown()
        tester_bus.shutdown()


POLICIES = textwrap.dedent("""
    import os, sys, threading
    sys.path.insert(0, sys.argv[1])
    from uds_bench import Bench, bus_pair
    from hevhil.dbc import load_dbc
    from ecu_node.diag.transport import serve
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))  # the node's loop thread
    server_bus, _ = bus_pair("virtual")
    endpoint = serve(server_bus, Bench(load_dbc()).server)
    own = threading.get_native_id()
    others = [t.native_id for t in threading.enumerate() if t.native_id != own]
    print(os.sched_getscheduler(0), *sorted({os.sched_getscheduler(tid) for tid in others}))
    endpoint.stop()
""")


def _fifo_allowed() -> bool:
    try:
        return os.sched_get_priority_max(os.SCHED_FIFO) > 0 and os.geteuid() == 0
    except (AttributeError, OSError):
        return False


@pytest.mark.skipif(not _fifo_allowed(), reason="needs root for SCHED_FIFO")
def test_diagnostic_threads_run_below_a_real_time_loop() -> None:
    here = os.path.dirname(__file__)
    done = subprocess.run([sys.executable, "-c", POLICIES, here], capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    loop, *diagnostics = (int(p) for p in done.stdout.split())
    assert loop == os.SCHED_FIFO and diagnostics == [os.SCHED_OTHER]
