"""Plant and ECU wired directly in one process, for reports, tests and sweeps.

The order of one control step is the one the two nodes follow over a bus in
lockstep: plant measurements -> PLANT frames -> ECU step -> ECU_Command frame ->
two 1 ms plant steps. With `quantise=True` every value crosses the same DBC
encode/decode the bus applies, so a lockstep run over CAN must give the same
trace to floating-point noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hevhil.config import Config
from hevhil.harness.link import DirectLink, Link
from hevhil.runtime import metrics
from hevhil.runtime.drive_cycle import target_speed_kmh
from hevhil.runtime.trace import Trace

PLANT_DT = 0.001        # plant step [s]
STEPS_PER_CONTROL = 2   # the ECU closes the loop every 2 ms (DBC cycle time)
CASES = ("I", "II", "III")


@dataclass
class SimResult:
    case: str
    metrics: dict
    trace: dict[str, np.ndarray] = field(repr=False)
    energy: dict = field(default_factory=dict, repr=False)

    def summary(self) -> dict:
        return {"case": self.case, **self.metrics}


def simulate(config: Config, case: str, *, quantise: bool = True, link: Link | None = None,
             duration_s: float | None = None, plant_vehicle: dict | None = None,
             spec: object | None = None) -> SimResult:
    """Run one case of the scenario in process and return its metrics and trace.

    `plant_vehicle` gives the plant other parameters than the ECU's nominal
    `config.vehicle` (robustness sweeps: the ECU keeps its model, the plant varies).
    `spec` (an `ecu_node.ecu.CaseSpec`) replaces the case's laws (the ablations).
    """
    from ecu_node.ecu import Ecu
    from plant_node.plant import Plant

    scenario = config.scenario
    plant = Plant(config.vehicle if plant_vehicle is None else plant_vehicle,
                  initial_speed_kmh=scenario["drive_cycle"][0][1])
    ecu = Ecu(config.vehicle, scenario, config.controllers, case, spec)  # type: ignore[arg-type]
    if link is None:
        link = Link.from_default_dbc() if quantise else DirectLink()
    duration = scenario["duration_s"] if duration_s is None else duration_s
    slope = math.atan(scenario["slope_percent"] / 100.0)
    trace = Trace()
    n_control = round(duration / (PLANT_DT * STEPS_PER_CONTROL))
    t_c_ecu = np.empty(n_control)  # the clutch torque the ECU's motor laws took, per step
    for k in range(n_control):
        t_k = k * STEPS_PER_CONTROL * PLANT_DT
        seen = link.plant_to_ecu(plant.measurements(), k)
        commands = link.ecu_to_plant(ecu.step(seen, t_k), k)
        t_c_ecu[k] = ecu.t_c
        for _ in range(STEPS_PER_CONTROL):
            plant.step(commands, PLANT_DT, slope=slope)
            trace.record(plant.t, target_speed_kmh(scenario["drive_cycle"], plant.t),
                         plant.measurements(), commands)
    arrays = trace.arrays()
    # The clutch torque the ECU's motor laws took at t_k, beside the plant's at t_k (the sample
    # the step's measurements came from), held to the next control step.
    index = np.minimum((np.arange(len(trace)) + 1) // STEPS_PER_CONTROL, n_control - 1)
    arrays["T_c_ecu"] = t_c_ecu[index]
    return SimResult(case=case, metrics=metrics.compute(arrays), trace=arrays,
                     energy=plant.energy())
