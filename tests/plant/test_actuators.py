"""Engine, motor and starter envelopes and lags; the engine's firing ripple."""

from __future__ import annotations

import numpy as np
import pytest
from driving import DT, changed, command, run

from hevhil.config.vehicle import VehicleConfig
from plant_node.plant import Plant

RPM = np.pi / 30  # rad/s per r/min


def test_engine_torque_and_power_stay_inside_800_nm_and_162_kw(vehicle: VehicleConfig) -> None:
    """Full load first clutched to the bus (torque-limited), then free-revving (power-limited)."""
    plant = Plant(vehicle, initial_speed_kmh=20.0)

    def schedule(t: float) -> dict[str, float]:
        if t < 1.0:
            return command(StarterReq=1, IgnitionReq=1)
        force = 15000.0 if t < 3.0 else 0.0
        return command(IgnitionReq=1, EngineTorqueReq=800.0, ClutchForceReq=force)

    rows = np.array(run(plant, schedule, 5.0, lambda p: (p.torques()["engine"],
                                                         p.measurements()["EngineSpeed"])))
    torque, power = rows[:, 0], rows[:, 0] * rows[:, 1] * RPM
    assert torque.max() <= 800.0 and torque.max() > 799.0       # the torque limit is reached
    assert power.max() <= 162e3 * (1 + 1e-12) and power.max() > 161e3   # and so is the power
    assert rows[:, 1].max() < vehicle.engine.governor_speed_rpm


def test_engine_torque_follows_a_first_order_lag(vehicle: VehicleConfig) -> None:
    plant = Plant(vehicle)
    run(plant, lambda t: command(StarterReq=1, IgnitionReq=1), 1.0)
    tau = vehicle.engine.time_constant
    torque = run(plant, lambda t: command(StarterReq=1, IgnitionReq=1, EngineTorqueReq=100.0),
                 tau, lambda p: p.torques()["engine"])
    assert torque[-1] == pytest.approx(100.0 * (1 - np.exp(-1)), rel=1e-9)


def test_motor_torque_and_power_stay_inside_850_nm_and_95_kw(vehicle: VehicleConfig) -> None:
    plant = Plant(vehicle)
    schedule = lambda t: command(MotorTorqueReq=2000.0 if t < 10.0 else -2000.0)  # noqa: E731
    rows = np.array(run(plant, schedule, 12.0, lambda p: (p.torques()["motor"],
                                                          p.measurements()["MotorSpeed"])))
    torque, power = rows[:, 0], rows[:, 0] * rows[:, 1] * RPM
    assert np.abs(torque).max() <= 850.0 and torque.max() > 849.0 and torque.min() < -849.0
    assert np.abs(power).max() <= 95e3 * (1 + 1e-12)
    assert power.max() > 94.9e3 and power.min() < -94.9e3     # constant-power region reached


def test_starter_drags_the_engine_to_about_idle(vehicle: VehicleConfig) -> None:
    plant = Plant(vehicle)
    speed = run(plant, lambda t: command(StarterReq=1), 4.0,
                lambda p: p.measurements()["EngineSpeed"])
    assert 700.0 <= speed[-1] <= 800.0                          # idle 700-750 r/min
    assert abs(speed[-1] - speed[-500]) < 1.0                   # settled there
    assert plant.energy()["starter_work"] > 0.0
    speed = run(plant, lambda t: command(), 1.0, lambda p: p.measurements()["EngineSpeed"])
    assert speed[-1] < 0.8 * speed[0] and min(speed) >= 0.0     # off: coasts down, never back


def ripple_run(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    def schedule(t: float) -> dict[str, float]:
        return command(StarterReq=int(t < 1.0), IgnitionReq=1, EngineTorqueReq=60.0)

    run(plant, schedule, 1.5)
    rows = np.array(run(plant, schedule, 0.5, lambda p: (p.torques()["engine_ripple"],
                                                         p.measurements()["EngineSpeed"])))
    return rows[:, 0], rows[:, 1]


def test_ripple_frequency_is_three_times_the_engine_speed(vehicle: VehicleConfig) -> None:
    ripple, rpm = ripple_run(Plant(vehicle))
    rising = np.nonzero((ripple[:-1] < 0) & (ripple[1:] >= 0))[0]
    revolutions = np.sum(rpm) / 60.0 * DT
    assert abs(len(rising) - 3 * revolutions) <= 1.0           # 3 pulses per revolution
    spectrum = np.abs(np.fft.rfft(ripple * np.hanning(len(ripple)), n=1 << 16))
    peak_hz = np.argmax(spectrum) / ((1 << 16) * DT)
    assert peak_hz == pytest.approx(3 * rpm.mean() / 60.0, rel=0.02)
    assert np.abs(ripple).max() == pytest.approx(0.3 * 60.0, rel=0.01)


def test_ripple_switches_off(vehicle: VehicleConfig) -> None:
    ripple, rpm = ripple_run(Plant(changed(vehicle, "ripple", enabled=False)))
    assert np.all(ripple == 0.0) and rpm.mean() > 700.0
