"""Real DBC traffic for the watch tests: every message at its DBC cycle time, E2E-protected.

`frames(dbc, ticks)` yields the frames of `ticks` 2 ms control steps in bus order (each frame
encoded by hevhil.protocol.codec, so counters and CRCs are the nodes' own); `send_paced` puts them
on a bus on the 2 ms grid (clock.Pacer), as the nodes do. `python tests/watch/traffic.py PORT S`
runs it as a separate process; `... count PORT` is the baseline receiver (a bare python-can
`recv` loop) that prints "ready", then how many frames came until a second of silence.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator

import can

from hevhil.canio.bus import add_bus_arguments, open_bus
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import Dbc, load_dbc
from hevhil.runtime.clock import Pacer
from hevhil.runtime.nodes import heartbeat

TICK_NS = load_dbc().control_period_ns  # the shipped DBC's control step
SIGNALS = {
    "PLANT_Torques": {"ClutchTorque": 120.5, "LoadTorque": 80.0, "VehicleAccel": 0.4},
    "PLANT_Speeds": {"EngineSpeed": 800.0, "MotorSpeed": 1170.0, "VehicleSpeed": 20.0,
                     "ClutchState": 1},
    "ECU_Command": {"EngineTorqueReq": 150.0, "MotorTorqueReq": 100.0, "ClutchForceReq": 4000.0,
                    "StarterReq": 0, "IgnitionReq": 1, "DriveMode": 3},
    "PLANT_Status": {"WheelSpeed": 90.0, "LiningTemp": 80.0, "EngineOn": 1, "CommandTimeout": 0,
                     "DbcMismatch": 0, "Overruns": 2, "LatenessMax": 0.4, "Gear": 3},
    "ECU_Status": {"Case": 2, "PlantDataInvalid": 0, "DbcMismatch": 0, "SlidingVariable": 0.1,
                   "EngineSpeedTarget": 1170.0, "Overruns": 0},
}


def frames(dbc: Dbc, ticks: int) -> Iterator[tuple[int, can.Message]]:
    """(tick, frame) for `ticks` control steps; slow messages on their own cycle."""
    encoders = {m.name: Encoder(dbc, m.name) for m in dbc.db.messages}
    signals = dict(SIGNALS)
    signals["PLANT_Heartbeat"] = signals["ECU_Heartbeat"] = heartbeat(dbc)
    order = ("PLANT_Torques", "PLANT_Speeds", "ECU_Command", "PLANT_Status", "ECU_Status",
             "PLANT_Heartbeat", "ECU_Heartbeat")
    for k in range(ticks):
        for name in order:
            if k % (dbc.cycle_ns(name) // TICK_NS) == 0:
                yield k, encoders[name].encode(signals[name], step=k)  # Step, where it has one


def send_paced(bus: can.BusABC, dbc: Dbc, ticks: int) -> int:
    """Send `ticks` control steps on the 2 ms grid; return the number of frames sent."""
    pacer = Pacer(TICK_NS)
    pacer.start()
    sent, current = 0, -1
    for k, frame in frames(dbc, ticks):
        if k != current:
            pacer.wait()
            current = k
        bus.send(frame)
        sent += 1
    return sent


def count_received(bus: can.BusABC, silence_s: float = 1.0, first_s: float = 60.0) -> int:
    """Frames received until `silence_s` without one (waiting `first_s` for the first)."""
    count = 0
    while bus.recv(timeout=silence_s if count else first_s) is not None:
        count += 1
    return count


def default_bus(port: int) -> can.BusABC:
    """hevhil's default udp_multicast bus on `port` (loopback: nothing leaves the host)."""
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    bus, _ = open_bus(parser.parse_args(["-i", "udp_multicast", "--bus-kwargs", f"port={port}"]))
    return bus


if __name__ == "__main__":
    if sys.argv[1] == "count":
        with default_bus(int(sys.argv[2])) as rx:
            print("ready", flush=True)
            print(count_received(rx), flush=True)
    else:
        with default_bus(int(sys.argv[1])) as out:
            print(send_paced(out, load_dbc(), int(float(sys.argv[2]) * 1e9 // TICK_NS)),
                  flush=True)
