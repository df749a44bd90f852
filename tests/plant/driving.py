"""A small open-loop driver for the plant tests (no bus, no ECU): commands, a run, a transition."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from hevhil.config.vehicle import VehicleConfig
from hevhil.protocol.dbc import load_dbc
from plant_node.plant import Plant

DT = 0.001
COMMAND_SIGNALS = load_dbc().app_signals("ECU_Command")


def command(**signals: float) -> dict[str, float]:
    """An ECU_Command mapping with every DBC signal zero unless given."""
    unknown = set(signals) - set(COMMAND_SIGNALS)
    assert not unknown, f"not ECU_Command signals: {unknown}"
    return {**dict.fromkeys(COMMAND_SIGNALS, 0.0), **signals}


def changed(vehicle: VehicleConfig, section: str, **values: Any) -> VehicleConfig:
    """`vehicle` with some keys of one section replaced (checked as vehicle.yaml would be)."""
    data = vehicle.model_dump()
    data[section].update(values)
    return VehicleConfig.model_validate(data)


def run(plant: Plant, schedule: Callable[[float], Mapping[str, float]], duration: float,
        probe: Callable[[Plant], object] | None = None) -> list[Any]:
    """Step the plant for `duration` s with commands schedule(t); collect probe(plant)."""
    out = []
    for _ in range(round(duration / DT)):
        plant.step(schedule(plant.t), DT)
        if probe is not None:
            out.append(probe(plant))
    return out


def transition(t: float) -> dict[str, float]:
    """Open-loop EV -> engine start -> clutch slip -> lock -> hybrid at about 20 km/h."""
    if t < 1.0:                       # EV cruise on the motor
        return command(MotorTorqueReq=60.0)
    if t < 2.0:                       # starter drags the engine up, injection on
        return command(MotorTorqueReq=60.0, StarterReq=1, IgnitionReq=1, EngineTorqueReq=40.0)
    if t < 4.0:                       # engine below motor speed: clutch ramp slips it up
        force = min(4000.0, 4000.0 * (t - 2.0) / 0.5)
        return command(MotorTorqueReq=120.0, IgnitionReq=1, EngineTorqueReq=120.0,
                       ClutchForceReq=force)
    return command(MotorTorqueReq=20.0, IgnitionReq=1, EngineTorqueReq=150.0,
                   ClutchForceReq=8000.0)  # hybrid: locked, engine drives
