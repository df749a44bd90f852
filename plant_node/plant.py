"""The parallel-HEV plant: one pure, clock-free object stepped by the node loop.

    plant = Plant(vehicle_cfg, initial_speed_kmh=0.0)
    plant.step(commands, dt, slope=0.0)   # commands keyed by ECU_Command signal names
    plant.measurements()                  # keyed by PLANT signal names, DBC units

A thin class over the compiled step (plant_node.stepper, where the clutch's hybrid logic is
described) and its state record: the node, the in-process loop (hevhil.harness), the tests
and the tools all step the plant through this API.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hevhil.compiled import record
from hevhil.config.vehicle import VehicleConfig
from plant_node import stepper
from plant_node.clutch import ClutchState
from plant_node.driveline import AUX_NAMES, POWER_NAMES, kinetic_energy, road_resistance
from plant_node.params import Params, params_from_config, plant_record
from plant_node.units import kmh_to_m_s

COMMANDS = ("IgnitionReq", "StarterReq", "EngineTorqueReq", "MotorTorqueReq",
            "ClutchForceReq")  # the order of stepper.step's command
INTEGER_SIGNALS = ("ClutchState", "EngineOn", "Gear")
STATE_FIELDS = {"w_e": "w_e", "w_m": "w_m", "w_w": "w_w", "theta_s": "theta_s",
                "theta_e": "theta_e", "lining_temp": "lining_temp", "engine_torque": "act_e",
                "motor_torque": "act_m", "clutch_force": "act_f"}  # PlantState's, the record's


@dataclass(frozen=True)
class PlantState:
    """A snapshot of the plant's states in SI units (degC for the lining)."""

    w_e: float
    w_m: float
    w_w: float
    theta_s: float
    theta_e: float
    lining_temp: float
    engine_torque: float   # combustion torque actuator after its lag (before the envelope)
    motor_torque: float    # motor torque after its lag (before the envelope)
    clutch_force: float    # clutch normal force after its lag
    clutch: ClutchState


def initial_state(p: Params, rec: np.ndarray, initial_speed_kmh: float) -> np.ndarray:
    """Cruising at `initial_speed_kmh` in EV, the shaft pre-twisted by the road load."""
    st = record(stepper.STATE)
    s = st[0]
    v0 = kmh_to_m_s(initial_speed_kmh)
    ts0 = p.r_w * road_resistance(rec[0], v0, 0.0)
    ww = v0 / p.r_w
    s["w_m"], s["w_w"], s["theta_s"], s["lining_temp"] = ww * p.i_tot, ww, ts0 / p.k_s, p.t_amb
    s["act_m"] = ts0 / p.i_tot
    s["ke0"] = kinetic_energy(rec[0], stepper.state_y(s))
    return st


class Plant:
    """Engine - dry clutch - motor - AMT - final drive - compliant shaft - wheels - road."""

    def __init__(self, vehicle: VehicleConfig | Mapping[str, Any],
                 initial_speed_kmh: float = 0.0) -> None:
        self.p = params_from_config(vehicle)
        self.record = plant_record(self.p)
        self.st = initial_state(self.p, self.record, initial_speed_kmh)
        self._measured: dict[str, float] | None = None  # of the current state, once asked
        self._t = 0.0  # the step's own count (the record's), kept here: read at every step

    # ---- public API ----------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time [s], counted as steps * dt (never accumulated)."""
        return self._t

    @property
    def unconverged_events(self) -> int:
        """Clutch events located short of their tolerance."""
        return int(self.st[0]["unconverged"])

    @property
    def state(self) -> PlantState:
        s = self.st[0]
        return PlantState(**{name: float(s[field]) for name, field in STATE_FIELDS.items()},
                          clutch=ClutchState(int(s["mode"])))

    def step(self, commands: Mapping[str, float], dt: float, slope: float = 0.0) -> None:
        """Advance by dt [s] holding the commands; slope [rad], positive uphill."""
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        cmd = tuple([float(commands.get(name, 0.0)) for name in COMMANDS])
        self._t = float(stepper.step(self.st, self.record, cmd, float(dt), float(slope)))
        self._measured = None

    def warm_up(self) -> None:
        """Load (or compile) the step's machine code now, on a copy of the state: a node
        calls it before its loop, so the first paced step does not pay for it."""
        scratch = self.st.copy()
        stepper.step(scratch, self.record, (0.0, 0.0, 0.0, 0.0, 0.0), 1e-3, 0.0)
        stepper.measure(scratch, self.record)

    def measurements(self) -> dict[str, float]:
        """PLANT_* signals in DBC units, from the state at the end of the last step.

        They cost a derivative evaluation, and a node asks for them more than once per state
        (the trace, then the frames), so they are worked out once per step."""
        if self._measured is None:
            values = dict(zip(stepper.MEASURED, stepper.measure(self.st, self.record),
                              strict=True))
            for name in INTEGER_SIGNALS:
                values[name] = int(values[name])
            self._measured = values
        return dict(self._measured)

    def torques(self) -> dict[str, float]:
        """Actual torques [Nm] now (diagnostics and tests; not on the bus)."""
        out = dict(zip(AUX_NAMES, stepper.torques(self.st, self.record), strict=True))
        out["engine_ripple"] = out.pop("engine_instant") - out["engine"]
        return out

    def energy(self) -> dict[str, float]:
        """Energies [J] since the start: works in, losses out, kinetic now and at start."""
        s = self.st[0]
        books = {name: float(w) for name, w in zip(POWER_NAMES, s["work"], strict=True)}
        books["kinetic"] = kinetic_energy(self.record[0], stepper.state_y(s))
        books["kinetic_initial"] = float(s["ke0"])
        return books
