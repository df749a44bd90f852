"""Clutch state logic: lock only when speeds meet and torque fits, break away, no chatter."""

from __future__ import annotations

import numpy as np
import pytest
from driving import changed, command, run, transition
from numba import njit

from hevhil.config.vehicle import VehicleConfig
from plant_node.driveline import friction_coefficient
from plant_node.params import params_from_config, plant_record
from plant_node.plant import Plant
from plant_node.stepper import locate_zero_of


def record(plant: Plant) -> tuple[int, float, float, float]:
    m, tq = plant.measurements(), plant.torques()
    slip = (m["EngineSpeed"] - m["MotorSpeed"]) * np.pi / 30
    return m["ClutchState"], slip, m["ClutchTorque"], tq["clutch_capacity"]


def changes(states: list[int]) -> list[tuple[int, int]]:
    return [(a, b) for a, b in zip(states, states[1:], strict=False) if a != b]


def test_locks_once_where_the_slip_crosses_zero_within_capacity(vehicle: VehicleConfig) -> None:
    plant = Plant(vehicle, initial_speed_kmh=20.0)
    rows = run(plant, transition, 8.0, record)
    states = [r[0] for r in rows]
    assert changes(states) == [(0, 1), (1, 2)]           # no chattering
    k = states.index(2)
    slip_before, step_change = rows[k - 1][1], rows[k - 1][1] - rows[k - 2][1]
    assert slip_before < 0 < slip_before + 1.5 * step_change   # zero reached within the step
    for _state, slip, torque, cap in rows[k:]:
        assert slip == 0.0 and abs(torque) <= cap


def test_no_lock_when_speeds_meet_but_torque_exceeds_capacity(vehicle: VehicleConfig) -> None:
    """Engine at high torque through a weak clamp: it overtakes the motor and keeps slipping."""
    plant = Plant(vehicle, initial_speed_kmh=20.0)

    def schedule(t: float) -> dict[str, float]:
        if t < 1.5:
            return command(MotorTorqueReq=60.0, StarterReq=1, IgnitionReq=1)
        return command(MotorTorqueReq=60.0, IgnitionReq=1, EngineTorqueReq=600.0,
                       ClutchForceReq=600.0)

    rows = run(plant, schedule, 3.0, record)
    states, slips = [r[0] for r in rows], np.array([r[1] for r in rows])
    assert slips[1600] < 0 < slips[-1]                    # the speeds met and passed
    assert 2 not in states
    assert changes(states) == [(0, 1)]
    slipping = np.array(states) == 1
    torques = np.sign([r[2] for r in rows])
    assert np.all(torques[slipping & (slips > 0)] == 1)    # torque follows the slip direction
    assert np.all(torques[slipping & (slips < 0)] == -1)


def test_breaks_away_once_when_clamp_drops_under_torque(vehicle: VehicleConfig) -> None:
    plant = Plant(vehicle, initial_speed_kmh=20.0)

    def schedule(t: float) -> dict[str, float]:
        if t < 6.0:
            return transition(t)
        return command(MotorTorqueReq=20.0, IgnitionReq=1, EngineTorqueReq=600.0,
                       ClutchForceReq=1000.0)

    rows = run(plant, schedule, 7.0, record)
    states = [r[0] for r in rows]
    assert changes(states[5000:]) == [(2, 1)]
    k = states.index(1, 5000)
    assert all(abs(r[2]) <= r[3] for r in rows[5000:k])   # held while it fitted
    state, slip, torque, cap = rows[k]
    assert torque == pytest.approx(cap)                   # slipping at kinetic capacity
    assert all(r[1] > 0 for r in rows[k + 1:])             # engine runs away, no relock


def test_mu_falls_with_lining_temperature(vehicle: VehicleConfig) -> None:
    p = plant_record(params_from_config(vehicle))[0]
    temps = np.linspace(20.0, 300.0, 15)
    mus = np.array([friction_coefficient(p, t) for t in temps])
    assert np.all(np.diff(mus) <= 0) and mus[0] > mus[-1]
    assert mus.min() >= vehicle.thermal.mu_min and mus.max() <= vehicle.thermal.mu_max
    assert friction_coefficient(p, vehicle.thermal.reference_degc) == pytest.approx(0.3)
    constant = plant_record(params_from_config(changed(vehicle, "thermal", enabled=False)))[0]
    assert {friction_coefficient(constant, t) for t in temps} == {vehicle.clutch.mu0}


def test_long_slip_heats_the_lining_and_lowers_capacity(vehicle: VehicleConfig) -> None:
    """Engine held slower than the motor under a firm clamp: capacity per newton drops."""
    plant = Plant(vehicle, initial_speed_kmh=40.0)
    schedule = lambda t: command(MotorTorqueReq=400.0, ClutchForceReq=3000.0)  # noqa: E731
    rows = run(plant, schedule, 0.5, lambda p: (p.measurements()["LiningTemp"],
                                                p.torques()["clutch_capacity"]
                                                / p.state.clutch_force,
                                                p.measurements()["ClutchState"]))
    first, last = rows[100], rows[-1]
    assert last[0] > first[0] + 5.0                      # degC
    k_mu, t_ref = vehicle.thermal.mu_temp_coeff, vehicle.thermal.reference_degc
    expected = (1 - k_mu * (last[0] - t_ref)) / (1 - k_mu * (first[0] - t_ref))
    assert last[1] / first[1] == pytest.approx(expected, rel=1e-6) and expected < 0.995
    assert all(r[2] == 1 for r in rows[100:])


@njit
def _line(t: float, ctx: tuple[()]) -> float:
    return 0.4e-3 - t


@njit
def _jump(t: float, ctx: tuple[()]) -> float:
    return 1.0 if t < 0.3e-3 else -1.0


def test_the_event_search_converges_on_a_smooth_crossing() -> None:
    t, converged = locate_zero_of(_line)((), 0.4e-3, -0.6e-3, 1e-3, tol=1e-12)
    assert converged and t == pytest.approx(0.4e-3, abs=1e-12)


def test_an_event_search_that_cannot_converge_says_so_and_ends_at_the_crossing() -> None:
    """A function that jumps across zero never gets within the tolerance: the search ends at
    its last estimate, which brackets the jump, and reports that it did not converge."""
    t, converged = locate_zero_of(_jump)((), 1.0, -1.0, 1e-3, tol=1e-9, iterations=60)
    assert not converged and t == pytest.approx(0.3e-3, abs=1e-6)


def test_every_clutch_event_of_a_transition_is_located_within_its_tolerance(
        vehicle: VehicleConfig) -> None:
    plant = Plant(vehicle, initial_speed_kmh=20.0)
    states = run(plant, transition, 8.0, lambda p: p.measurements()["ClutchState"])
    assert {0, 1, 2} <= set(states) and plant.unconverged_events == 0
