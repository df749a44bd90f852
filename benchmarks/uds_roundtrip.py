"""UDS round trip: udsoncan reading DIDs from the ECU's UDS server in another process.

    .ci/host-only python -m benchmarks.uds_roundtrip [--requests N]

Over udp_multicast on a private port, the server is `ecu_node.diag`'s Diagnostics bundle in a
child process (its endpoint polled by one thread, live values published once). Three figures:
one DID in single frames; 13 DIDs in one 103-byte answer (first frame, flow control, 14
consecutive frames); and the floor, one CAN frame echoed by a child with python-can alone.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import can

from benchmarks.procs import ROOT, child_env
from benchmarks.stats import summarise_ns
from hevhil.canio.bus import free_udp_port, open_bus
from hevhil.harness.supervisor import Child, module_argv
from hevhil.protocol.uds.catalog import PHYSICAL_REQUEST_ID, RESPONSE_ID, SERVER_RECEIVE_IDS

READY_S = 60.0  # a child's start-up, bounded
ONE_DID = [0xFD02]
THIRTEEN_DIDS = [0xF195, 0xF18C, 0xFD00, 0xFD01, 0xFD02, 0xFD03, 0xFD04, 0xFD05, 0xFD06,
                 0xFD07, 0xFD10, 0xFD11, 0xFD20]


def _bus_args(port: int) -> argparse.Namespace:
    return argparse.Namespace(interface="udp_multicast", channel=None, bus_kwargs={"port": port})


def _serve(port: int) -> None:
    from ecu_node.diag.diagnostics import Diagnostics, default_serial
    from ecu_node.diag.live import LiveValues
    from hevhil.protocol.dbc import load_dbc
    from hevhil.protocol.uds.catalog import CALIBRATION_DIDS
    from hevhil.protocol.uds.security import resolve_secret

    initial = {name: low for _, name, _, _, low, _ in CALIBRATION_DIDS}
    diag = Diagnostics.create(load_dbc(), default_serial(), resolve_secret(None), initial,
                              lambda changes: None)
    diag.live.publish(LiveValues(1.0, 2, 3, 20.0, -1.0, 10.0, 50.0, 300.0, 0, False))
    bus, _ = open_bus(_bus_args(port), SERVER_RECEIVE_IDS)
    diag.start_thread(bus)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})  # taken below, not fatal
    print("ready", flush=True)
    signal.sigwait({signal.SIGTERM})  # until the parent stops us
    diag.stop()
    bus.shutdown()


def _echo(port: int) -> None:
    bus, _ = open_bus(_bus_args(port), [PHYSICAL_REQUEST_ID])
    print("ready", flush=True)
    while (frame := bus.recv(5.0)) is not None:
        bus.send(can.Message(arbitration_id=RESPONSE_ID, data=frame.data, is_extended_id=False))
    bus.shutdown()


def _child(mode: str, port: int) -> Child:
    child = Child(mode, module_argv("benchmarks.uds_roundtrip", mode, str(port)), cwd=ROOT,
                  env=child_env())
    child.wait_for("ready", READY_S)
    return child


def _stop(child: Child) -> None:
    """SIGTERM (the server's signal to stop, once it has stopped its thread), then SIGKILL."""
    child.stop()


def _timed(call: Callable[[], object], n: int) -> dict[str, float]:
    for _ in range(n // 20):  # warm-up
        call()
    samples = []
    for _ in range(n):
        start = time.perf_counter_ns()
        call()
        samples.append(time.perf_counter_ns() - start)
    return summarise_ns(samples)


def _line(label: str, s: dict[str, float]) -> str:
    return f"{label}: p50 {s['p50_us']:.0f} us, p99 {s['p99_us']:.0f} us, max {s['max_us']:.0f} us"


def measure(n: int) -> list[str]:
    import isotp
    import udsoncan
    from udsoncan.client import Client
    from udsoncan.connections import PythonIsoTpConnection

    lines = []
    port = free_udp_port()
    echo = _child("--echo", port)
    bus, _ = open_bus(_bus_args(port), [RESPONSE_ID])
    ping = can.Message(arbitration_id=PHYSICAL_REQUEST_ID, data=bytes.fromhex("0322FD02"),
                       is_extended_id=False)
    lines.append(_line("python-can frame echo", _timed(lambda: (bus.send(ping), bus.recv(2)), n)))
    bus.shutdown()
    _stop(echo)

    port = free_udp_port()
    server = _child("--serve", port)
    bus, _ = open_bus(_bus_args(port), [RESPONSE_ID])
    notifier = can.Notifier(bus, [], timeout=0.05)
    address = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=PHYSICAL_REQUEST_ID,
                            rxid=RESPONSE_ID)
    stack = isotp.NotifierBasedCanStack(bus, notifier, address=address,
                                        params={"tx_padding": 0xCC, "blocksize": 0})
    codecs: dict[int | str, Any] = {did: udsoncan.DidCodec(">B") for did in (0xFD01, 0xFD02)}
    codecs.update({did: udsoncan.AsciiCodec(20) for did in (0xF195, 0xF18C)})
    codecs.update({did: udsoncan.DidCodec(">H") for did in (0xFD11,)})
    codecs.update({did: udsoncan.DidCodec(">i" if did == 0xFD03 else ">I")
                   for did in THIRTEEN_DIDS if did not in codecs})
    with Client(PythonIsoTpConnection(stack), config={"data_identifiers": codecs,
                                                      "use_server_timing": False}) as client:
        lines.append(_line("UDS read, one DID", _timed(
            lambda: client.read_data_by_identifier(ONE_DID), n)))
        lines.append(_line("UDS read, 13 DIDs (103 bytes)", _timed(
            lambda: client.read_data_by_identifier(THIRTEEN_DIDS), n)))
    notifier.stop()
    bus.shutdown()
    _stop(server)
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.uds_roundtrip",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=2000, metavar="N")
    parser.add_argument("--serve", type=int, metavar="PORT", help=argparse.SUPPRESS)
    parser.add_argument("--echo", type=int, metavar="PORT", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve:
        _serve(args.serve)
    elif args.echo:
        _echo(args.echo)
    else:
        print("\n".join(measure(args.requests)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
