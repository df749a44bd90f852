"""The ECU's clutch torque: Eq. 3 on its own clamp-force command, or the bus's (measured)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from ecu_node.clutch_torque import ClutchModel, ClutchTorqueEstimate, sgn
from ecu_node.ecu import Ecu
from ecu_node.mode_manager import Mode
from ecu_node.params import nominal_from_config
from ecu_node.protocol import EcuProtocol
from hevhil.config import load_config
from hevhil.protocol.dbc import load_dbc

CONFIG = load_config("config")
DBC = load_dbc()
DT = DBC.control_period_ns / 1e9
# Eq. 3 by hand for the vehicle.yaml clutch (R 0.215 m, r 0.12 m, N_c 2, mu 0.3) at 1 kN:
# 2 * 2 * 0.3 * (0.215^3 - 0.12^3) * 1000 / (3 * (0.215^2 - 0.12^2))
#   = 1.2 * 0.008210375 * 1000 / 0.095475 = 103.19 Nm
EQ_3_AT_1KN = 103.19


def test_nominal_capacity_is_eq_3_with_the_lining_radii() -> None:
    n = nominal_from_config(CONFIG.vehicle, CONFIG.scenario)
    assert n.clutch_torque_per_newton * 1000.0 == pytest.approx(EQ_3_AT_1KN, abs=0.01)
    assert n.clutch_force_lag == CONFIG.vehicle.clutch.force_time_constant


def test_eq_3_branches_and_eq_4_sign() -> None:
    est = ClutchTorqueEstimate(ClutchModel(torque_per_newton=0.10319, force_lag=0.025),
                               force=1000.0)
    assert est.torque(0, 80.0, 120.0, t_i=55.0) == 0.0  # unlock
    assert est.torque(1, 80.0, 120.0, t_i=55.0) == pytest.approx(-103.19)  # slower engine
    assert est.torque(1, 130.0, 120.0, t_i=55.0) == pytest.approx(103.19)
    assert est.torque(2, 80.0, 120.0, t_i=55.0) == 55.0  # lock: the driving plate's T_i
    assert sgn(0.0) == 1.0 and sgn(-1e-9) == -1.0  # Eq. 4: dw >= 0 is +1


def test_the_force_follows_the_command_through_the_actuator_lag() -> None:
    est = ClutchTorqueEstimate(ClutchModel(torque_per_newton=0.1, force_lag=0.025))
    for _ in range(25):
        est.advance(2000.0, 0.001)
    assert est.force == pytest.approx(2000.0 * (1.0 - math.exp(-1.0)), rel=1e-12)
    est.advance(0.0, 0.0)  # no time, no change
    assert est.force == pytest.approx(2000.0 * (1.0 - math.exp(-1.0)), rel=1e-12)


SLIPPING = {"EngineSpeed": 900.0, "MotorSpeed": 1200.0, "VehicleSpeed": 19.6,
            "ClutchState": 1, "ClutchTorque": -40.0}


def ecu_in_slip(source: str) -> Ecu:
    gains = CONFIG.controllers
    gains = gains.model_copy(update={"clutch_torque": gains.clutch_torque.model_copy(
        update={"source": source})})
    ecu = Ecu(replace(CONFIG, controllers=gains), EcuProtocol.from_dbc(DBC), "II")
    ecu.step(SLIPPING, 13.0 - DT)
    ecu.modes.force(Mode.CLUTCH_SLIP, 13.0)
    for k in range(101):
        ecu.step(SLIPPING, 13.0 + DT * k)
    return ecu


def test_by_default_the_ecu_estimates_and_does_not_read_the_bus() -> None:
    """0.2 s into the slip the ECU asked for the kiss force plus the ramp; the force it
    believes acts lags that by the 25 ms actuator; the bus's -40 Nm plays no part."""
    assert CONFIG.controllers.clutch_torque.source == "estimate"
    ecu = ecu_in_slip("estimate")
    clutch = CONFIG.controllers.clutch
    asked = clutch.kiss_force_n + clutch.ramp_rate_n_per_s * (0.2 - DT)  # the last command
    believed = asked - clutch.ramp_rate_n_per_s * 0.025  # a ramp lags by the time constant
    assert ecu.clutch.force == pytest.approx(believed, abs=2.0)
    assert ecu.t_c == pytest.approx(-EQ_3_AT_1KN * ecu.clutch.force / 1000.0, rel=1e-3)
    assert ecu.smc.terms["-T_c"] == pytest.approx(-ecu.t_c)


def test_measured_takes_the_buss_clutch_torque() -> None:
    ecu = ecu_in_slip("measured")
    assert ecu.t_c == -40.0 and ecu.smc.terms["-T_c"] == 40.0
