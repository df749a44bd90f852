"""The plant's public surface: DBC-named measurements, count-based time, initial EV state."""

from __future__ import annotations

from pathlib import Path

import cantools
import pytest
from driving import command

from hevhil.config import load_model
from hevhil.config.vehicle import VehicleConfig
from hevhil.errors import ConfigError
from hevhil.protocol.dbc import PROTOCOL_SIGNALS, load_dbc
from plant_node.clutch import ClutchState
from plant_node.plant import Plant

ROOT = Path(__file__).resolve().parents[2]
DBC, VEHICLE_YAML = ROOT / "dbc" / "hev_powertrain.dbc", ROOT / "config" / "vehicle.yaml"
# filled in by the node loop or the codec, not by the physics
LOOP_SIGNALS = PROTOCOL_SIGNALS | {"CommandTimeout", "DbcMismatch", "Overruns", "LatenessMax"}


def test_measurements_are_the_dbc_plant_signals(vehicle: VehicleConfig) -> None:
    db = cantools.database.load_file(str(DBC))
    physics = {s.name for m in db.messages if m.senders == ["PLANT"] for s in m.signals
               if s.name not in LOOP_SIGNALS | {"DbcHash", "ProtocolVersion"}}
    plant = Plant(vehicle)
    plant.step(command(), 0.001)
    assert set(plant.measurements()) == physics


def test_a_command_of_every_dbc_signal_drives_the_plant(vehicle: VehicleConfig) -> None:
    plant = Plant(vehicle)
    for _ in range(100):
        plant.step(command(MotorTorqueReq=200.0), 0.001)  # every ECU_Command signal given
    assert plant.measurements()["VehicleSpeed"] > 0.0


def test_time_counts_steps(vehicle: VehicleConfig) -> None:
    plant = Plant(vehicle)
    for k in range(1, 1001):
        plant.step(command(), 0.001)
        assert plant.t == k * 0.001


def test_starts_in_ev_at_the_drive_cycle_speed(vehicle: VehicleConfig) -> None:
    plant = Plant(vehicle, initial_speed_kmh=20.0)
    m = plant.measurements()
    assert m["VehicleSpeed"] == pytest.approx(20.0)
    assert m["MotorSpeed"] == pytest.approx(1170.0, rel=0.01)    # docs/vehicle.md: third gear
    assert m["EngineSpeed"] == 0.0 and m["EngineOn"] == 0 and m["Gear"] == 3
    assert plant.state.clutch is ClutchState.UNLOCKED
    assert plant.state.theta_s > 0.0                             # shaft carries the road load
    energy = plant.energy()
    assert energy["kinetic"] == energy["kinetic_initial"] > 0.0


def test_bad_vehicle_value_names_file_and_key(tmp_path: Path) -> None:
    text = VEHICLE_YAML.read_text().replace("mu0: 0.3 ", "mu0: abc ")
    bad = tmp_path / "vehicle.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=r"vehicle\.yaml: clutch\.mu0: expected a number"):
        load_model(bad, VehicleConfig)


def test_rejects_non_positive_step(vehicle: VehicleConfig) -> None:
    with pytest.raises(ValueError, match="dt must be positive"):
        Plant(vehicle).step(command(), 0.0)


def test_measurements_are_worked_out_once_per_step_and_follow_each_step(
        vehicle: VehicleConfig) -> None:
    plant, twin = Plant(vehicle), Plant(vehicle)
    for each in (plant, twin):
        each.step(command(MotorTorqueReq=200.0), 0.001)
    first = plant.measurements()
    first["MotorSpeed"] = -1.0  # a caller's copy: changing it changes nothing in the plant
    again = plant.measurements()
    assert again == twin.measurements() and again["MotorSpeed"] != -1.0  # as if asked first
    plant.step(command(MotorTorqueReq=200.0), 0.001)
    assert plant.measurements()["MotorSpeed"] > again["MotorSpeed"]  # the next state's


def test_the_plant_clutch_states_are_the_dbc_value_table() -> None:
    """The plant writes ClutchState as its own enum's number: the DBC's table gives them."""
    table = load_dbc(DBC).enum("ClutchState")
    assert {s.name: s.value for s in ClutchState} == {s.name: s.value for s in table}
