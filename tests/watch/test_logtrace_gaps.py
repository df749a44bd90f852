"""A trace rebuilt from frames with real losses: rows missing from the 2 ms grid are filled,
by linear interpolation (states: the last value), and the losses show in what was skipped."""

from __future__ import annotations

import numpy as np
import pytest

from hevhil.analysis.logtrace import trace_from_frames
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime.trace import KMH

STEPS = 200
LOST_A = {50, 51}  # two in a row: the counter check counts them (LOST)
LOST_B = set(range(100, 106))  # six in a row: a WRONGSEQUENCE, and that frame is not used
CYCLE = [(0.0, 10.0), (10.0, 10.0)]
COMMAND = {"EngineTorqueReq": 0.0, "MotorTorqueReq": 50.0, "ClutchForceReq": 0.0,
           "StarterReq": 0, "IgnitionReq": 0, "DriveMode": 0}


def speed_kmh(k: int) -> float:
    return 10.0 + 0.05 * k  # whole counts of VehicleSpeed's 0.05 km/h


def frames(lost: set[int]):
    dbc = load_dbc()
    torques, speeds = Encoder(dbc, "PLANT_Torques"), Encoder(dbc, "PLANT_Speeds")
    command = Encoder(dbc, "ECU_Command")
    period_s = dbc.control_period_ns / 1e9
    for k in range(STEPS):
        stamp = 1.7e9 + k * period_s
        measured = {"ClutchTorque": 0.0, "LoadTorque": 10.0, "VehicleAccel": 0.2,
                    "EngineSpeed": 0.0, "MotorSpeed": 1000.0, "VehicleSpeed": speed_kmh(k),
                    "ClutchState": 1 if k >= 100 else 0}
        sent = [torques.encode(measured), speeds.encode(measured, step=k),
                command.encode(COMMAND, step=k)]
        if k in lost:
            sent.pop(1)  # this step's PLANT_Speeds never made it into the log
        for frame in sent:
            frame.timestamp = stamp
            yield frame


def test_lost_rows_are_filled_and_the_losses_counted() -> None:
    rebuilt = trace_from_frames(frames(LOST_A | LOST_B), load_dbc(), CYCLE)
    assert rebuilt.rows_filled == len(LOST_A) + len(LOST_B) + 1  # + the out-of-sequence one
    assert rebuilt.skipped == {"wrong_sequence": 1}
    trace = rebuilt.trace
    assert len(trace["t"]) == STEPS
    expected_v = np.array([speed_kmh(k) for k in range(STEPS)]) * KMH
    np.testing.assert_allclose(trace["v"], expected_v, rtol=1e-12)  # linear, so exact
    # a state is held, not interpolated: the clutch changed at step 100, inside the gap
    assert list(trace["clutch_state"][99:108]) == [0.0] * 8 + [1.0]


def test_a_whole_log_needs_no_filling() -> None:
    rebuilt = trace_from_frames(frames(set()), load_dbc(), CYCLE)
    assert rebuilt.rows_filled == 0 and not rebuilt.skipped
    assert rebuilt.frames == 3 * STEPS
    assert rebuilt.trace["v_target"] == pytest.approx(10.0 * KMH)
