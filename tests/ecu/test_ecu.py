"""The Ecu end to end against a tiny rigid test driveline (not the plant node)."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from ecu_node.ecu import CaseSpec, Ecu
from ecu_node.mode_manager import Mode
from ecu_node.protocol import EcuProtocol
from hevhil.config import Config, load_config
from hevhil.errors import ConfigError
from hevhil.protocol.dbc import load_dbc

CONFIG = load_config("config")
DBC = load_dbc()
PROTOCOL = EcuProtocol.from_dbc(DBC)
CASES = DBC.cases
RPM = math.pi / 30.0
DT = DBC.control_period_ns / 1e9
COMMANDED = ("EngineTorqueReq", "MotorTorqueReq", "ClutchForceReq")
# the DBC's ECU_Command ranges, read from the cantools database, not from the ECU's protocol
RANGES = {s.name: (s.minimum, s.maximum) for name in ("ECU_Command", "ECU_Status")
          for s in DBC.db.get_message_by_name(name).signals}


def with_controllers(config: Config, **sections: dict[str, object]) -> Config:
    """`config` with some keys of some controllers.yaml sections changed (typed, frozen)."""
    gains = config.controllers
    for name, values in sections.items():
        gains = gains.model_copy(update={name: getattr(gains, name).model_copy(update=values)})
    return replace(config, controllers=gains)


@dataclass
class MiniPlant:
    """Engine | dry clutch | motor rigidly geared to the bus; Euler at 0.5 ms, lagged actuators."""

    j_e: float = 1.5
    j_eq: float = 32.0  # motor + vehicle + wheels at the motor shaft
    ratio: float = 11.074
    w_e: float = 0.0
    w_m: float = 0.0
    t_e: float = 0.0
    t_m: float = 0.0
    force: float = 0.0
    t_c: float = 0.0
    locked: bool = False

    def measurements(self) -> dict[str, float]:
        state = 0 if self.force < 20.0 else (2 if self.locked else 1)
        return {"EngineSpeed": self.w_e / RPM, "MotorSpeed": self.w_m / RPM,
                "VehicleSpeed": self.w_m * 0.5 / self.ratio * 3.6, "ClutchState": state,
                "ClutchTorque": self.t_c, "LoadTorque": self._road() / self.ratio,
                "VehicleAccel": 0.0}

    def _road(self) -> float:
        v = self.w_m * 0.5 / self.ratio
        return (15000 * 9.81 * 0.008 * math.tanh(v / 0.05) + 0.6 * 4.5 * v * v) * 0.5

    def step(self, cmd: dict[str, float], dt: float, sub: int = 4) -> None:
        h = dt / sub
        for _ in range(sub):
            firing = cmd["IgnitionReq"] and self.w_e > 300 * RPM
            self.t_e += (cmd["EngineTorqueReq"] * firing - self.t_e) * h / 0.1
            self.t_m += (cmd["MotorTorqueReq"] - self.t_m) * h / 0.005
            self.force += (cmd["ClutchForceReq"] - self.force) * h / 0.025
            starter = 250.0 * min(max((800 * RPM - self.w_e) / (300 * RPM), 0.0), 1.0)
            engine = self.t_e + starter * cmd["StarterReq"] - (45 + 0.14 * self.w_e) * (
                self.w_e > 0)
            load = self.t_m - self._road() / self.ratio
            cap = 0.3 * 0.172 * 2 * max(self.force, 0.0) * (self.force >= 20.0)
            if self.locked:
                dw = (engine + load) / (self.j_e + self.j_eq)
                self.t_c = engine - self.j_e * dw
                self.locked = abs(self.t_c) <= cap
                self.w_e = self.w_m = self.w_m + h * dw
                continue
            slip = self.w_e - self.w_m
            self.t_c = cap * math.copysign(1.0, slip) if slip != 0.0 else 0.0
            w_e = max(self.w_e + h * (engine - self.t_c) / self.j_e, 0.0)
            w_m = self.w_m + h * (load + self.t_c) / self.j_eq
            if cap > 0.0 and (w_e - w_m) * slip <= 0.0 and self.w_e > 300 * RPM:
                self.locked = True  # speeds met: lock at the common momentum speed
                w_e = w_m = (self.j_e * w_e + self.j_eq * w_m) / (self.j_e + self.j_eq)
            self.w_e, self.w_m = w_e, w_m


def run(case: str, seconds: float = 18.0) -> tuple[list[dict], list[dict]]:
    ecu = Ecu(CONFIG, PROTOCOL, case)
    plant, outs, statuses = MiniPlant(), [], []
    for k in range(round(seconds / DT)):
        out = ecu.step(plant.measurements(), k * DT)
        plant.step(out, DT)
        outs.append(out)
        statuses.append(ecu.status())
    return outs, statuses


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple[list[dict], list[dict]]]:
    """Each case through the scenario's transition (to 18 s) on the mini plant, once."""
    return {case: run(case) for case in CASES}


def _within_dbc(out: dict[str, float]) -> bool:
    ok = all(RANGES[k][0] <= out[k] <= RANGES[k][1] for k in COMMANDED)
    return ok and out["StarterReq"] in (0.0, 1.0) and out["IgnitionReq"] in (0.0, 1.0) and (
        out["DriveMode"] in {float(m) for m in Mode})


@pytest.mark.parametrize("case", CASES)
def test_each_case_completes_the_transition(runs, case: str) -> None:
    outs, statuses = runs[case]
    modes = [int(o["DriveMode"]) for o in outs]
    sequence = [m for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]]
    assert sequence == [Mode.EV, Mode.ENGINE_START, Mode.SPEED_SYNC, Mode.CLUTCH_SLIP,
                        Mode.CLUTCH_LOCK, Mode.HYBRID], case
    assert all(s["Case"] == DBC.case_code(case) for s in statuses)


@pytest.mark.parametrize("case", CASES)
def test_outputs_always_within_dbc_ranges(runs, case: str) -> None:
    outs, statuses = runs[case]
    assert all(_within_dbc(o) for o in outs)
    for signal in ("SlidingVariable", "EngineSpeedTarget"):
        low, high = RANGES[signal]
        assert all(low <= s[signal] <= high for s in statuses), signal


def test_cases_identical_outside_the_slip(runs) -> None:
    outs = {case: runs[case][0] for case in CASES}
    slip = [i for i, o in enumerate(outs["I"]) if o["DriveMode"] == Mode.CLUTCH_SLIP][0]
    assert slip > 5000  # the EV drive and the engine start lie before it
    for case in ("II", "III"):
        assert outs[case][:slip] == outs["I"][:slip], case


def test_random_measurements_never_leave_the_dbc_ranges() -> None:
    rng = np.random.default_rng(3)
    ecus = [Ecu(CONFIG, PROTOCOL, c) for c in CASES]
    for k in range(1000):
        meas = {"EngineSpeed": rng.uniform(0, 4000), "MotorSpeed": rng.uniform(0, 4000),
                "VehicleSpeed": rng.uniform(0, 100), "ClutchState": int(rng.integers(0, 3)),
                "ClutchTorque": rng.uniform(-2048, 2047.5),
                "LoadTorque": rng.uniform(-2048, 2047.5)}
        for ecu in ecus:
            assert _within_dbc(ecu.step(meas, 10.0 + k * DT))


def test_missing_plant_data_is_the_safe_state() -> None:
    ecu = Ecu(CONFIG, PROTOCOL, "II")
    out = ecu.step({"EngineSpeed": 750.0, "MotorSpeed": float("nan"), "VehicleSpeed": 21.0,
                    "ClutchState": 0, "ClutchTorque": 0.0}, 0.0)
    assert out == {"EngineTorqueReq": 0.0, "MotorTorqueReq": 0.0, "ClutchForceReq": 0.0,
                   "StarterReq": 0.0, "IgnitionReq": 0.0, "DriveMode": float(Mode.SAFE)}
    assert ecu.status()["PlantDataInvalid"] == 1.0


def test_unknown_case_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="case: expected one of I, II, III"):
        Ecu(CONFIG, PROTOCOL, "IV")


def test_resync_to_hybrid_keeps_the_clutch_clamped() -> None:
    ecu = Ecu(CONFIG, PROTOCOL, "III")
    ecu.resync(Mode.HYBRID, 20.0)
    meas = {"EngineSpeed": 1250.0, "MotorSpeed": 1250.0, "VehicleSpeed": 22.0, "ClutchState": 2,
            "ClutchTorque": 100.0}
    out = ecu.step(meas, 20.0)
    assert out["DriveMode"] == Mode.HYBRID
    assert out["ClutchForceReq"] == CONFIG.vehicle.clutch.max_force
    assert out["IgnitionReq"] == 1.0 and out["EngineTorqueReq"] > 0.0
    with pytest.raises(ValueError, match="EV or HYBRID"):
        ecu.resync(Mode.CLUTCH_SLIP, 21.0)


SLIPPING = {"EngineSpeed": 900.0, "MotorSpeed": 1200.0, "VehicleSpeed": 19.6,
            "ClutchState": 1, "ClutchTorque": -40.0}


def slip_step(case: str, spec: CaseSpec | None = None) -> tuple[Ecu, dict[str, float]]:
    """An ECU of ``case`` 0.2 s into a slip that began at 13.0 s (the same inputs each time)."""
    ecu = Ecu(CONFIG, PROTOCOL, case, spec)
    ecu.step(SLIPPING, 13.0 - DT)  # EV: the driver model and the EMS have a history
    ecu.modes.force(Mode.CLUTCH_SLIP, 13.0)
    for k in range(101):
        out = ecu.step(SLIPPING, 13.0 + DT * k)
    return ecu, out


@pytest.mark.parametrize(("case", "smc", "gp_smc", "fuzzy"), [
    ("I", False, False, False), ("II", True, False, False), ("III", False, True, True)])
def test_each_case_runs_the_laws_table_4_gives_it(case: str, smc: bool, gp_smc: bool,
                                                  fuzzy: bool) -> None:
    """Which controllers a slip of each case actually steps (Table 4: I none, II SMC, III
    GP-SMC and the fuzzy PI)."""
    ecu, _ = slip_step(case)
    assert (bool(ecu.smc.terms), bool(ecu.gp_smc.terms), bool(ecu.fuzzy.terms)) == (
        smc, gp_smc, fuzzy)


MEASURED_T_C = with_controllers(CONFIG, clutch_torque={"source": "measured"})


def test_case_ii_engine_is_case_is_and_its_motor_torque_is_eq_13_by_hand() -> None:
    """0.2 s into a slip that began at 13.0 s with the motor at 1200 r/min and the bus at
    19.6 km/h (the clutch torque -40 Nm as measured, to keep the sum short), Eq. 13 worked out
    from the vehicle data, the drive cycle and the surface's gains, not from the code's terms."""
    _, out_i = slip_step("I")
    ecu = Ecu(MEASURED_T_C, PROTOCOL, "II")
    ecu.step(SLIPPING, 13.0 - DT)
    ecu.modes.force(Mode.CLUTCH_SLIP, 13.0)
    for k in range(101):
        out_ii = ecu.step(SLIPPING, 13.0 + DT * k)
    assert out_ii["EngineTorqueReq"] == out_i["EngineTorqueReq"]  # "still followed ... the EMS"
    body, gb, sf = CONFIG.vehicle.vehicle, CONFIG.vehicle.gearbox, CONFIG.controllers.surface
    r_w, mass, ratio = body.wheel_radius, body.mass, gb.ratio * 4.9
    k, alpha, chi, sigma = sf.k, sf.alpha_per_s, sf.chi_nm, sf.sigma_rad_s
    accel = (28.3 - 20.0) / 3.6 / 5.0  # the cycle's 13-18 s ramp [m/s^2]
    x, t = 1200.0 * RPM, 0.2
    x_d0, x_d = 20.0 / 3.6 / r_w * ratio, (20.0 / 3.6 + accel * t) / r_w * ratio
    x_d_rate = accel / r_w * ratio
    m0 = k * (x - x_d0)  # S(0) = 0
    lagrange = m0 * math.exp(-alpha * t)
    v = 19.6 / 3.6
    road = (mass * 9.81 * 0.008 * math.tanh(v / 0.05) + 4.5 * 19.6**2 / 21.15) * r_w  # Eq. 2
    j_w = 70.0 + mass * r_w**2
    s = k * (x - x_d) - lagrange
    u = (0.8 * x_d_rate  # J_m x_d'
         - 0.8 / k * lagrange * alpha  # -(J_m/k) M0 alpha exp(-alpha t)
         + 40.0  # -T_c
         + (j_w * (x_d_rate - lagrange * alpha / k) / ratio + road) / ratio  # wheel side
         - chi * s / (abs(s) + sigma))  # -chi theta(s)
    assert out_ii["MotorTorqueReq"] == pytest.approx(u, rel=1e-9)


def test_case_iii_engine_follows_the_driven_plate_speed_by_the_fuzzy_pi() -> None:
    ecu, out = slip_step("III")
    assert ecu.status()["EngineSpeedTarget"] == pytest.approx(1200.0)
    assert ecu.fuzzy.terms["e"] == pytest.approx((1200.0 - 900.0) * RPM)
    assert out["EngineTorqueReq"] > slip_step("II")[1]["EngineTorqueReq"]
    assert ecu.gp_smc.terms["x_pred"] != 0.0  # the motor on GP-SMC


@pytest.mark.parametrize("case", CASES)
def test_every_case_closes_the_clutch_on_the_same_ramp(case: str) -> None:
    _, out = slip_step(case)
    clutch = CONFIG.controllers.clutch
    assert out["ClutchForceReq"] == pytest.approx(clutch.kiss_force_n
                                                  + clutch.ramp_rate_n_per_s * 0.2)


def test_the_active_damper_is_off_by_default() -> None:
    assert CONFIG.controllers.anti_jerk.gain_nm_s_per_rad == 0.0
    ecu, out = slip_step("II")
    assert ecu.damper.correction == 0.0 and ecu.damper.twist_rate == 0.0  # never stepped
    on = with_controllers(CONFIG, anti_jerk={"gain_nm_s_per_rad": 15.0, "filter_s": 0.005})
    damped = Ecu(on, PROTOCOL, "II")
    damped.step(SLIPPING, 13.0 - DT)
    damped.modes.force(Mode.CLUTCH_SLIP, 13.0)
    for k in range(101):
        damped_out = damped.step(SLIPPING, 13.0 + DT * k)
    assert damped_out["MotorTorqueReq"] == pytest.approx(out["MotorTorqueReq"]
                                                         + damped.damper.correction)


def test_a_deep_copy_runs_on_its_own_state_bound_to_its_own_laws() -> None:
    """The warm-up steps a deep copy: the copy answers as the original, and what it does
    (a resync, steps) lands in its own state and its laws' views of it, not the original's."""
    ecu = Ecu(load_config(), EcuProtocol.from_dbc(load_dbc()), "III")
    seen = {"EngineSpeed": 0.0, "MotorSpeed": 900.0, "VehicleSpeed": 20.0, "ClutchState": 0,
            "ClutchTorque": 0.0}
    for k in range(5):
        ecu.step(seen, 0.002 * k)
    twin = copy.deepcopy(ecu)
    assert twin.step(seen, 0.01) == ecu.step(seen, 0.01)
    twin.resync(Mode.HYBRID, 0.012)
    assert twin.modes.mode == twin.mode == Mode.HYBRID and twin.modes.entered == 0.012
    assert ecu.mode == ecu.modes.mode != Mode.HYBRID
    assert np.shares_memory(twin.modes.st, twin.st) and not np.shares_memory(twin.st, ecu.st)
