"""FaultLink: whole-step delay and seeded loss between encoder and decoder, nothing else."""

from __future__ import annotations

import math

import pytest

from hevhil.harness.faultlink import FaultLink, delay_steps
from hevhil.harness.link import Link
from hevhil.protocol.dbc import load_dbc

STEPS = 400


def measurements(k: int) -> dict[str, float]:
    """A plant stream whose every value changes each step (so a late value is visible)."""
    return {"EngineSpeed": 700.0 + k, "MotorSpeed": 1000.0 + 0.5 * k,
            "VehicleSpeed": 10.0 + 0.01 * k, "ClutchState": k % 3, "ClutchTorque": 0.25 * k,
            "LoadTorque": 50.0 + 0.1 * k, "VehicleAccel": 0.001 * k, "WheelSpeed": 60 + 0.1 * k,
            "LiningTemp": 40.0 + 0.01 * k, "EngineOn": k % 2, "Gear": 3}


def commands(k: int) -> dict[str, float]:
    return {"EngineTorqueReq": 0.5 * k, "MotorTorqueReq": 100.0 - 0.5 * k,
            "ClutchForceReq": 10.0 * k, "StarterReq": k % 2, "IgnitionReq": 1,
            "DriveMode": k % 4}


def run(link) -> tuple[list[dict], list[dict]]:
    to_ecu = [link.plant_to_ecu(measurements(k), k) for k in range(STEPS)]
    to_plant = [link.ecu_to_plant(commands(k), k) for k in range(STEPS)]
    return to_ecu, to_plant


@pytest.fixture(scope="module")
def dbc():
    return load_dbc()


@pytest.fixture(scope="module")
def reference(dbc) -> tuple[list[dict], list[dict]]:
    return run(Link(dbc))


@pytest.mark.parametrize(("ms", "steps"), [(0, 0), (0.9, 0), (1, 1), (2, 1), (3, 2), (5, 3),
                                           (20, 10)])
def test_delay_rounds_to_whole_control_steps(ms: float, steps: int) -> None:
    assert delay_steps(ms, 2_000_000) == steps  # with 2 ms control steps


def test_no_faults_is_exactly_the_plain_link(dbc, reference) -> None:
    assert run(FaultLink(dbc, seed=3)) == reference


@pytest.mark.parametrize("delay_ms", [2, 10, 20])
def test_delay_shows_the_value_sent_whole_steps_earlier(dbc, reference, delay_ms) -> None:
    d = delay_steps(delay_ms, dbc.control_period_ns)
    to_ecu, to_plant = run(FaultLink(dbc, delay_ms=delay_ms))
    assert to_ecu[:d] == [{}] * d and to_plant[:d] == [{}] * d   # nothing has arrived yet
    ref_ecu, ref_plant = reference
    for k in range(d, STEPS):
        # counters and E2E fields travel with the frame, so the late view is identical
        assert to_ecu[k] == ref_ecu[k - d]
        assert to_plant[k] == ref_plant[k - d]


def test_loss_drops_the_share_asked_and_the_receiver_keeps_the_last_value(dbc) -> None:
    loss = 0.2
    link = FaultLink(dbc, loss=loss, seed=11)
    to_ecu, _ = run(link)
    sent, dropped = link.counts()["frames_sent"], link.counts()["frames_dropped"]
    assert sent == STEPS * 3                        # two PLANT frames + one ECU_Command a step
    sigma = math.sqrt(sent * loss * (1 - loss))
    assert abs(dropped - sent * loss) < 4 * sigma   # binomial, 4 sigma
    held = [k for k in range(1, STEPS)
            if to_ecu[k]["EngineSpeed"] != measurements(k)["EngineSpeed"]]
    assert held, "some PLANT_Speeds frames must have been lost"
    for k in held:   # a lost frame leaves the previous value in place, never a blank
        assert to_ecu[k]["EngineSpeed"] == to_ecu[k - 1]["EngineSpeed"]


def test_loss_pattern_follows_the_seed(dbc) -> None:
    same = [run(FaultLink(dbc, loss=0.1, seed=(5, 2)))[0] for _ in range(2)]
    other = run(FaultLink(dbc, loss=0.1, seed=(5, 3)))[0]
    assert same[0] == same[1]
    assert other != same[0]


def test_everything_lost_leaves_the_receivers_empty(dbc) -> None:
    to_ecu, to_plant = run(FaultLink(dbc, loss=1.0))
    assert all(view == {} for view in to_ecu + to_plant)
