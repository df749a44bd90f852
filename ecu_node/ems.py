"""Energy management: split the driver's torque demand between engine and motor.

The paper does not give its EMS; its cases I and II drive the engine (and in case I the motor
too) by its commands while the clutch slips ("the control commands for the engine and motor
came directly from the energy management strategy"). What those commands are during the slip
it does not say. Our choice: the hybrid split from the start of the engagement, the engine's
share rising at a limited rate (``engine_rate``). (The paper's "With the gradual increase in
engine torque, the motor torque decreased to 100 Nm" describes what follows the lock; the rate
limit borrows its "gradual", the split's start at the slip is ours.) The motor takes the rest of
the demand beyond the engine torque the ECU believes is acting (its request through the
engine's lag), so the engine's slow response is not a hole in the torque. The EMS knows nothing
of the clutch: that is what "without coordinated control" leaves it. The engine's share (0.8)
was chosen so that the motor settles near the paper's 100 Nm after the lock: that figure is
calibrated, not reproduced.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ecu_node.smc import torque_limit
from hevhil.compiled import jit, params_record, record

STATE = np.dtype([("engine", np.float64)])  # Nm, last engine command of the hybrid split


@dataclass(frozen=True)
class EmsParams:
    engine_share: float  # -, share of a positive demand the engine takes in hybrid mode
    engine_torque_limit: float  # Nm, engine's upper torque for the split (its efficient band)
    engine_rate: float  # Nm/s, fastest rise of the engine's torque command
    engine_t_max: float  # Nm
    engine_p_max: float  # W
    motor_t_max: float  # Nm
    motor_p_max: float  # W


class Split(NamedTuple):
    engine: float  # Nm net at the crank (friction not included)
    motor: float  # Nm at the motor shaft


# Torque split, all torques at the motor shaft (= crank when the clutch is locked). ``ev`` is
# pure; ``hybrid`` carries the engine command from one step to the next for its rate limit
# (``start_hybrid`` sets where it starts from).

@jit
def ev(p: Any, demand: float, w_m: float) -> Split:
    """EV: the motor takes the whole demand, within its limits."""
    lim = torque_limit(p.motor_t_max, p.motor_p_max, w_m)
    return Split(0.0, min(max(demand, -lim), lim))


@jit
def hybrid(s: Any, p: Any, demand: float, w: float, dt: float, engine_acting: float) -> Split:
    """HYBRID: engine its share up to its limit (rising at most ``engine_rate``), motor the
    rest of the demand beyond ``engine_acting``, the engine torque believed to act now
    (the command through the engine's lag); if the motor saturates, the engine tops up."""
    e_full = torque_limit(p.engine_t_max, p.engine_p_max, w)
    e_lim = min(p.engine_torque_limit, e_full)
    m_lim = torque_limit(p.motor_t_max, p.motor_p_max, w)
    target = min(max(p.engine_share * demand, 0.0), e_lim)
    shortfall = demand - target - m_lim  # the motor cannot carry the rest
    target = min(target + max(shortfall, 0.0), e_full)
    s.engine = min(target, s.engine + p.engine_rate * dt)  # falls freely
    motor = min(max(demand - engine_acting, -m_lim), m_lim)
    return Split(s.engine, motor)


@jit
def _ev(pr: np.ndarray, demand: float, w_m: float) -> Split:
    return ev(pr[0], demand, w_m)


@jit
def _hybrid(st: np.ndarray, pr: np.ndarray, demand: float, w: float, dt: float,
            engine_acting: float) -> Split:
    return hybrid(st[0], pr[0], demand, w, dt, engine_acting)


class Ems:
    """The split's kernels on a state record of its own (or the ECU's)."""

    def __init__(self, params: EmsParams, st: np.ndarray | None = None) -> None:
        self.params, self.pr = params, params_record(params)
        self.st = record(STATE) if st is None else st

    @property
    def engine(self) -> float:
        return float(self.st[0]["engine"])

    def ev(self, demand: float, w_m: float) -> Split:
        return Split(*_ev(self.pr, float(demand), float(w_m)))

    def start_hybrid(self, engine_now: float) -> None:
        """The split takes over the engine from the torque it has now (bumpless)."""
        self.st[0]["engine"] = engine_now

    def hybrid(self, demand: float, w: float, dt: float, engine_acting: float) -> Split:
        return Split(*_hybrid(self.st, self.pr, float(demand), float(w), float(dt),
                              float(engine_acting)))
