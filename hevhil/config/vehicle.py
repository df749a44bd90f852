"""Schema of config/vehicle.yaml: the plant's physical parameters, by component.

Ranges are physical sanity bands (wide enough for other buses and trucks), not
tuning limits; units follow the key names (SI unless *_rpm or *_degc).
"""

from __future__ import annotations

from typing import Annotated

from hevhil.config.schema import Boolean, Integer, Number, Section


class Body(Section):
    mass: Annotated[float, Number("kg", 500, 60000)]
    wheel_radius: Annotated[float, Number("m", 0.1, 1.5)]
    wheel_inertia: Annotated[float, Number("kg m^2", 0.1, 1000)]
    rotating_mass_factor: Annotated[float, Number("", 1.0, 1.5)]
    gravity: Annotated[float, Number("m/s^2", 9.7, 9.9)]


class Road(Section):
    rolling_coefficient: Annotated[float, Number("", 0.0, 0.05)]
    drag_area: Annotated[float, Number("m^2", 0.0, 20)]
    rolling_smoothing_speed: Annotated[float, Number("m/s", 0.001, 1.0)]


class Engine(Section):
    inertia: Annotated[float, Number("kg m^2", 0.05, 20)]
    max_torque: Annotated[float, Number("Nm", 1, 5000)]
    max_power: Annotated[float, Number("W", 1000, 1e6)]
    time_constant: Annotated[float, Number("s", 0.001, 2)]
    firing_speed_rpm: Annotated[float, Number("rpm", 50, 1000)]
    governor_speed_rpm: Annotated[float, Number("rpm", 1000, 8000)]
    governor_droop_rpm: Annotated[float, Number("rpm", 10, 2000)]
    friction_c0: Annotated[float, Number("Nm", 0, 500)]
    friction_c1: Annotated[float, Number("Nm s/rad", 0, 5)]
    friction_smoothing_speed: Annotated[float, Number("rad/s", 0.01, 20)]


class Starter(Section):
    stall_torque: Annotated[float, Number("Nm", 0, 2000)]
    knee_speed_rpm: Annotated[float, Number("rpm", 0, 2000)]
    cutoff_speed_rpm: Annotated[float, Number("rpm", 100, 3000)]


class Motor(Section):
    inertia: Annotated[float, Number("kg m^2", 0.01, 20)]
    max_torque: Annotated[float, Number("Nm", 1, 5000)]
    max_power: Annotated[float, Number("W", 1000, 1e6)]
    time_constant: Annotated[float, Number("s", 0.0005, 1)]


class Clutch(Section):
    outer_radius: Annotated[float, Number("m", 0.05, 0.5)]
    inner_radius: Annotated[float, Number("m", 0.02, 0.45)]
    friction_surfaces: Annotated[int, Integer(1, 16)]
    mu0: Annotated[float, Number("", 0.05, 0.8)]
    static_ratio: Annotated[float, Number("", 1.0, 2.0)]
    max_force: Annotated[float, Number("N", 100, 100000)]
    force_time_constant: Annotated[float, Number("s", 0.001, 1)]
    open_force: Annotated[float, Number("N", 0.1, 1000)]
    lock_slip_tol: Annotated[float, Number("rad/s", 1e-6, 1.0)]


class Thermal(Section):
    enabled: Annotated[bool, Boolean()]
    heat_capacity: Annotated[float, Number("J/K", 10, 1e6)]
    cooling: Annotated[float, Number("W/K", 0, 1e4)]
    ambient_degc: Annotated[float, Number("degC", -40, 150)]
    reference_degc: Annotated[float, Number("degC", -40, 400)]
    mu_temp_coeff: Annotated[float, Number("1/K", 0, 0.01)]
    mu_min: Annotated[float, Number("", 0.01, 0.8)]
    mu_max: Annotated[float, Number("", 0.05, 1.0)]


class Ripple(Section):
    enabled: Annotated[bool, Boolean()]
    amplitude: Annotated[float, Number("", 0, 3)]
    pulses_per_rev: Annotated[int, Integer(1, 8)]


class Gearbox(Section):
    gear: Annotated[int, Integer(1, 7)]
    ratio: Annotated[float, Number("", 0.3, 20)]
    final_drive: Annotated[float, Number("", 1, 20)]


class Shaft(Section):
    stiffness: Annotated[float, Number("Nm/rad", 100, 1e7)]
    damping: Annotated[float, Number("Nm s/rad", 0, 1e5)]


class VehicleConfig(Section):
    """vehicle.yaml: one section per component."""

    vehicle: Body
    road: Road
    engine: Engine
    starter: Starter
    motor: Motor
    clutch: Clutch
    thermal: Thermal
    ripple: Ripple
    gearbox: Gearbox
    shaft: Shaft
