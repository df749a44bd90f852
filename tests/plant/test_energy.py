"""Energy books over a whole EV -> hybrid transition: start, slip, lock, hybrid drive."""

from __future__ import annotations

import pytest
from driving import DT, run, transition

from hevhil.config.vehicle import VehicleConfig
from plant_node.plant import Plant

LOSSES = ("shaft_damping_loss", "road_loss", "engine_friction_loss", "grade_work")


def _sample(plant: Plant) -> tuple[int, float]:
    """(clutch state, clutch power T_c (w_e - w_m) [W]) at the end of a step."""
    state = plant.state
    return plant.measurements()["ClutchState"], plant.torques()["clutch"] * (state.w_e - state.w_m)


@pytest.fixture()
def books(vehicle: VehicleConfig) -> tuple[dict, list, Plant]:
    plant = Plant(vehicle, initial_speed_kmh=20.0)
    samples = run(plant, transition, 8.0, _sample)
    return plant.energy(), samples, plant


def test_run_goes_through_start_slip_and_lock(books: tuple[dict, list, Plant]) -> None:
    energy, samples, _ = books
    assert {0, 1, 2} <= {state for state, _ in samples}
    assert energy["starter_work"] > 1e3 and energy["clutch_loss"] > 100.0


def test_work_in_equals_kinetic_change_plus_dissipation(books: tuple[dict, list, Plant]) -> None:
    e, _, _ = books
    work_in = e["engine_work"] + e["motor_work"] + e["starter_work"]
    out = e["kinetic"] - e["kinetic_initial"] + e["clutch_loss"] + sum(e[k] for k in LOSSES)
    assert out == pytest.approx(work_in, rel=0.01)
    assert abs(out - work_in) / work_in < 1e-6  # RK4 books close far tighter than 1 %


def test_clutch_loss_booked_by_rk4_is_the_slip_power_summed_step_by_step(
        books: tuple[dict, list, Plant]) -> None:
    """The books integrate T_c * slip inside each step; summing the end-of-step power times
    the step (a rectangle rule on the same run) must come out the same to a percent."""
    e, samples, _ = books
    summed = sum(power for _, power in samples) * DT
    assert summed == pytest.approx(e["clutch_loss"], rel=0.01)


def test_lining_heat_equals_slip_energy(books: tuple[dict, list, Plant],
                                       vehicle: VehicleConfig) -> None:
    """C_th dT = slip heat - cooling: the temperature rise stores the slip energy."""
    e, _, plant = books
    th = vehicle.thermal
    stored = th.heat_capacity * (plant.state.lining_temp - th.ambient_degc)
    assert stored == pytest.approx(e["clutch_loss"], rel=0.02)  # cooling is a few W over 6 s
