"""Road-load balance and the drive shaft's free torsional mode against analytic values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from driving import DT, command, run

from hevhil.config.vehicle import VehicleConfig
from plant_node.plant import Plant

MOTOR_TORQUE = 80.0  # Nm


def road_force(cfg: VehicleConfig, v: float) -> float:
    """Eq. 2 on a flat road at cruising speed (rolling fully developed) [N]."""
    veh, road = cfg.vehicle, cfg.road
    return (veh.mass * veh.gravity * road.rolling_coefficient
            + road.drag_area * (3.6 * v) ** 2 / 21.15)


def steady_speed(cfg: VehicleConfig, t_motor: float) -> float:
    """Speed [m/s] where the motor's wheel force equals the road load (quadratic in v)."""
    veh, road, gb = cfg.vehicle, cfg.road, cfg.gearbox
    f_drive = t_motor * gb.ratio * gb.final_drive / veh.wheel_radius
    f_roll = veh.mass * veh.gravity * road.rolling_coefficient
    return math.sqrt((f_drive - f_roll) * 21.15 / road.drag_area) / 3.6


def test_steady_speed_is_the_road_load_balance(vehicle: VehicleConfig) -> None:
    v_ss = steady_speed(vehicle, MOTOR_TORQUE)
    plant = Plant(vehicle, initial_speed_kmh=3.6 * v_ss)
    speeds = run(plant, lambda t: command(MotorTorqueReq=MOTOR_TORQUE), 10.0,
                 lambda p: p.measurements()["VehicleSpeed"])
    np.testing.assert_allclose(speeds, 3.6 * v_ss, atol=0.01)  # km/h


@pytest.mark.parametrize("share", [0.9, 1.1])
def test_acceleration_off_balance_matches_eq2(vehicle: VehicleConfig, share: float) -> None:
    """Below / above the balance speed the bus speeds up / slows down at Eq. 2's rate."""
    veh, gb = vehicle.vehicle, vehicle.gearbox
    i, r_w = gb.ratio * gb.final_drive, veh.wheel_radius
    v0 = share * steady_speed(vehicle, MOTOR_TORQUE)
    plant = Plant(vehicle, initial_speed_kmh=3.6 * v0)
    v = np.array(run(plant, lambda t: command(MotorTorqueReq=MOTOR_TORQUE), 6.0,
                     lambda p: p.measurements()["VehicleSpeed"] / 3.6))
    window = v[2000:]  # after the shaft's start transient has decayed
    measured = (window[-1] - window[0]) / ((len(window) - 1) * DT)
    j_total = veh.wheel_inertia + veh.mass * r_w**2 + vehicle.motor.inertia * i**2
    expected = r_w * (MOTOR_TORQUE * i - r_w * road_force(vehicle, window.mean())) / j_total
    assert math.copysign(1.0, measured) == math.copysign(1.0, 1.0 - share)
    assert measured == pytest.approx(expected, rel=0.03)


def crossing_times(signal: np.ndarray) -> np.ndarray:
    """Zero-crossing times [s] located by linear interpolation between samples."""
    k = np.nonzero(np.sign(signal[:-1]) * np.sign(signal[1:]) < 0)[0]
    return (k + signal[k] / (signal[k] - signal[k + 1])) * DT


def test_free_torsional_frequency_matches_analytic(vehicle: VehicleConfig) -> None:
    veh, gb, sh = vehicle.vehicle, vehicle.gearbox, vehicle.shaft
    i = gb.ratio * gb.final_drive
    j1 = vehicle.motor.inertia * i**2          # motor reflected to the wheel side
    j2 = veh.wheel_inertia + veh.mass * veh.wheel_radius ** 2
    w_n = math.sqrt(sh.stiffness * (1 / j1 + 1 / j2))
    j_eq = j1 * j2 / (j1 + j2)
    w_d = math.sqrt(w_n**2 - (sh.damping / (2 * j_eq)) ** 2)
    plant = Plant(vehicle, initial_speed_kmh=20.0)   # clutch open, EV
    twist_rate = run(plant, lambda t: command(MotorTorqueReq=160.0), 1.5,   # torque step
                     lambda p: (p.measurements()["MotorSpeed"] / i
                                - p.measurements()["WheelSpeed"]) * math.pi / 30)
    crossings = crossing_times(np.array(twist_rate))
    assert len(crossings) >= 6
    period = 2 * np.mean(np.diff(crossings[:6]))
    measured = 2 * math.pi / period
    print(f"torsional mode: measured {measured / (2 * math.pi):.3f} Hz, "
          f"undamped analytic {w_n / (2 * math.pi):.3f} Hz")
    assert measured == pytest.approx(w_n, rel=0.02)
    assert measured == pytest.approx(w_d, rel=0.005)
