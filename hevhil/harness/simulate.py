"""Plant and ECU wired directly in one process, for reports, tests and sweeps.

The order of one control step is the one the two nodes follow over a bus in lockstep: plant
measurements -> PLANT frames -> ECU step -> ECU_Command frame -> the plant steps of one control
period. The period comes from the DBC (`LoopTiming`, as in the nodes), so a DBC with another
control period runs here at that period too. With `quantise=True` every value crosses the
same DBC encode/decode the bus applies, so a lockstep run over CAN must give the same trace to
floating-point noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ecu_node.ecu import CaseSpec, Ecu
from ecu_node.protocol import EcuProtocol
from hevhil.config import Config
from hevhil.config.vehicle import VehicleConfig
from hevhil.harness.link import DirectLink, Link
from hevhil.protocol.dbc import Dbc, load_dbc
from hevhil.runtime import metrics
from hevhil.runtime.drive_cycle import DriveCycle
from hevhil.runtime.nodes import LoopTiming
from hevhil.runtime.trace import Trace
from plant_node.plant import Plant


@dataclass
class SimResult:
    case: str
    metrics: dict[str, Any]
    trace: dict[str, np.ndarray] = field(repr=False)
    energy: dict[str, float] = field(default_factory=dict, repr=False)

    def summary(self) -> dict[str, Any]:
        return {"case": self.case, **self.metrics}


def simulate(config: Config, case: str, *, dbc: Dbc | None = None, quantise: bool = True,
             link: Link | DirectLink | None = None, duration_s: float | None = None,
             plant_vehicle: VehicleConfig | None = None,
             spec: CaseSpec | None = None) -> SimResult:
    """Run one case of the scenario in process and return its metrics and trace.

    `dbc` is the protocol (default: the shipped DBC); a given `link` must speak the same one.
    `plant_vehicle` gives the plant other parameters than the ECU's nominal `config.vehicle`
    (robustness sweeps: the ECU keeps its model, the plant varies). `spec` replaces the
    case's laws (the ablations).
    """
    dbc = load_dbc() if dbc is None else dbc
    timing = LoopTiming.from_dbc(dbc)
    scenario = config.scenario
    plant = Plant(config.vehicle if plant_vehicle is None else plant_vehicle,
                  initial_speed_kmh=scenario.drive_cycle[0][1])
    ecu = Ecu(config, EcuProtocol.from_dbc(dbc), case, spec)
    if link is None:
        link = Link(dbc) if quantise else DirectLink()
    slope = math.atan(scenario.slope_percent / 100.0)
    steps, dt = timing.steps_per_control, timing.plant_dt
    trace, cycle = Trace(), DriveCycle(scenario.drive_cycle)
    n_control = timing.control_steps(scenario.duration_s if duration_s is None else duration_s)
    t_c_ecu = np.empty(n_control)  # the clutch torque the ECU's motor laws took, per step
    for k in range(n_control):
        seen = link.plant_to_ecu(plant.measurements(), k)
        commands = link.ecu_to_plant(ecu.step(seen, timing.step_time(k)), k)
        t_c_ecu[k] = ecu.t_c
        for _ in range(steps):
            plant.step(commands, dt, slope=slope)
            t = plant.t
            trace.record(t, cycle.speed_kmh(t), plant.measurements(), commands)
    arrays = trace.arrays()
    # The clutch torque the ECU's motor laws took at t_k, beside the plant's at t_k (the sample
    # the step's measurements came from), held to the next control step.
    index = np.minimum((np.arange(len(trace)) + 1) // steps, n_control - 1)
    arrays["T_c_ecu"] = t_c_ecu[index]
    return SimResult(case=case, metrics=metrics.compute(arrays), trace=arrays,
                     energy=plant.energy())
