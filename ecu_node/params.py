"""The ECU's nominal plant knowledge, read from the typed vehicle and scenario configuration.

This is the one place that knows vehicle.yaml's key names. The control laws see only the
small frozen dataclass below (SI units), the way a calibration engineer's ECU carries its own
copy of the vehicle data rather than a handle on the plant.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hevhil.compiled import jit, params_record
from hevhil.config.scenario import ScenarioConfig
from hevhil.config.vehicle import VehicleConfig

RPM = math.pi / 30.0  # rad/s per r/min
KMH = 1.0 / 3.6  # m/s per km/h


@dataclass(frozen=True)
class Nominal:
    """Nominal vehicle parameters the ECU's models use (SI)."""

    mass: float  # kg
    r_w: float  # m
    j_w: float  # kg m^2, wheels
    j_e: float  # kg m^2, engine + driving plate
    j_m: float  # kg m^2, motor + driven plate
    i_g: float  # AMT ratio in the scenario's gear
    i_0: float  # final drive
    gravity: float  # m/s^2
    f_r: float  # rolling coefficient
    rolling_smoothing: float  # m/s, rolling resistance scaled by tanh(v / this)
    drag_area: float  # C_D A, m^2
    slope: float  # rad, road grade angle
    engine_t_max: float  # Nm
    engine_p_max: float  # W
    engine_fric_c0: float  # Nm
    engine_fric_c1: float  # Nm s/rad
    engine_lag: float  # s, engine torque time constant
    motor_t_max: float  # Nm
    motor_p_max: float  # W
    motor_lag: float  # s, motor torque time constant
    clutch_max_force: float  # N
    clutch_torque_per_newton: float  # Nm/N, mu0 R_eff N_c
    clutch_force_lag: float  # s, clamp-force actuator time constant
    shaft_stiffness: float  # k_s, Nm/rad at the wheels
    shaft_damping: float  # b_s, Nm s/rad at the wheels
    # Eq. 1's b_m (motor friction) and b_w (tyre damping): the plant models neither (the
    # tyres' losses are in the road load), so the ECU's model carries them as zero.
    b_m: float = 0.0  # Nm s/rad
    b_w: float = 0.0  # Nm s/rad

    @property
    def ratio(self) -> float:
        """i_g i_0, motor shaft to wheel."""
        return self.i_g * self.i_0

    @property
    def j_wheel_side(self) -> float:
        """Wheels plus the vehicle's mass at the wheels, J_w + m r_w^2 [kg m^2]."""
        return self.j_w + self.mass * self.r_w**2

    @property
    def j_eq(self) -> float:
        """Rigid driveline inertia reflected to the motor shaft (clutch open)."""
        return self.j_m + (self.j_w + self.mass * self.r_w**2) / self.ratio**2

    @functools.cached_property
    def record(self) -> np.ndarray:
        """The nominal data as the kernels read it, the derived values with it."""
        return params_record(self, ratio=self.ratio, j_wheel_side=self.j_wheel_side,
                             j_eq=self.j_eq)

    def road_torque(self, v: float) -> float:
        return road_torque(self.record[0], float(v))

    def road_gradient(self, w_m: float) -> float:
        return road_gradient(self.record[0], float(w_m))

    def engine_friction(self, w_e: float) -> float:
        return engine_friction(self.record[0], float(w_e))


@jit
def road_torque(n: Any, v: float) -> float:
    """Road-load torque at the wheels [Nm] at vehicle speed v [m/s] (the paper's Eq. 2,
    without its delta m dv/dt term, which is the vehicle's inertia); n: the nominal record."""
    v_kmh = v / KMH
    rolling = (n.mass * n.gravity * n.f_r * math.cos(n.slope)
               * math.tanh(v / n.rolling_smoothing))
    grade = n.mass * n.gravity * math.sin(n.slope)
    aero = n.drag_area * v_kmh * abs(v_kmh) / 21.15
    return (rolling + grade + aero) * n.r_w


@jit
def road_gradient(n: Any, w_m: float) -> float:
    """d(road torque at the wheels)/d(motor speed) [Nm s/rad]: the aero share."""
    v_kmh = w_m * n.r_w / n.ratio / KMH
    return 2.0 * n.drag_area * abs(v_kmh) / 21.15 * n.r_w * n.r_w / n.ratio / KMH


@jit
def engine_friction(n: Any, w_e: float) -> float:
    """Engine friction torque [Nm] the indicated request must add to get a net torque."""
    return n.engine_fric_c0 + n.engine_fric_c1 * w_e if w_e > 0.0 else 0.0


def nominal_from_config(vehicle: VehicleConfig, scenario: ScenarioConfig) -> Nominal:
    """Build :class:`Nominal` from vehicle.yaml and scenario.yaml (both already validated)."""
    veh, road, eng, mot, clu = (vehicle.vehicle, vehicle.road, vehicle.engine, vehicle.motor,
                                vehicle.clutch)
    r_o, r_i = clu.outer_radius, clu.inner_radius
    r_eff = 2.0 / 3.0 * (r_o**3 - r_i**3) / (r_o**2 - r_i**2)
    return Nominal(
        mass=veh.mass, r_w=veh.wheel_radius, j_w=veh.wheel_inertia,
        j_e=eng.inertia, j_m=mot.inertia, i_g=vehicle.gearbox.ratio,
        i_0=vehicle.gearbox.final_drive, gravity=veh.gravity, f_r=road.rolling_coefficient,
        rolling_smoothing=road.rolling_smoothing_speed, drag_area=road.drag_area,
        slope=math.atan(scenario.slope_percent / 100.0),
        engine_t_max=eng.max_torque, engine_p_max=eng.max_power,
        engine_fric_c0=eng.friction_c0, engine_fric_c1=eng.friction_c1,
        engine_lag=eng.time_constant,
        motor_t_max=mot.max_torque, motor_p_max=mot.max_power,
        motor_lag=mot.time_constant, clutch_max_force=clu.max_force,
        clutch_torque_per_newton=clu.mu0 * r_eff * clu.friction_surfaces,
        clutch_force_lag=clu.force_time_constant,
        shaft_stiffness=vehicle.shaft.stiffness, shaft_damping=vehicle.shaft.damping,
    )
