"""The clutch torque the motor laws cancel (the ``T_c`` of the paper's Eq. 13 and 16).

The paper (Applied Sciences 2022, 12(16), 8317), Eq. 3::

    T_c = 0                                                    unlock
          2 N_c mu_c (R^3 - r^3) F_c sgn(dw) / (3 (R^2 - r^2))  slip
          T_i                                                  lock

with Eq. 4's ``sgn(dw) = 1`` for ``dw >= 0``, -1 below. An ECU does not measure the torque a dry
clutch transmits; what it knows is the clamp force it asked for. So by default
(``clutch_torque.source: estimate`` in controllers.yaml) ``T_c`` is Eq. 3 on the ECU's own
data:

* unlocked (ClutchState from the bus): 0;
* slipping: the capacity ``mu0 R_eff N_c F`` with the nominal ``mu0`` and lining radii of
  vehicle.yaml, ``F`` the normal force the ECU's own force command makes through the actuator's
  nominal first-order lag, signed by ``sgn(w_e - w_m)`` (the DBC's sign: positive from the
  engine to the driven plate);
* locked: ``T_i``, "the input torque of the driving plate", the engine's net torque as the ECU
  models it (its request through the engine's lag; :mod:`ecu_node.ecu`).

The paper stresses that "the variation in the friction coefficient with the temperature of the
friction plate" makes the clutch torque nonlinear; the plant's lining heats and its mu falls,
and what the nominal mu0 misses is then part of Eq. 13's disturbance ``d`` ("it contains the
modeling error and parameter perturbation"), which the laws do not estimate (``d = 0``: the
switching term carries it). ``source: measured`` feeds the plant's ClutchTorque from the bus
instead (a test bench's view that no ECU has), for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hevhil.compiled import jit, params_record, record
from hevhil.protocol.tables import ClutchState

SLIPPING, LOCKED = int(ClutchState.SLIPPING), int(ClutchState.LOCKED)
STATE = np.dtype([("force", np.float64)])  # N, the normal force believed to act now


@dataclass(frozen=True)
class ClutchModel:
    """The ECU's nominal clutch: Eq. 3's constants and the actuator's lag."""

    torque_per_newton: float  # Nm/N: mu0 R_eff N_c, R_eff = 2 (R^3 - r^3) / (3 (R^2 - r^2))
    force_lag: float  # s, clamp-force actuator time constant


@jit
def sgn(dw: float) -> float:
    """Eq. 4: 1 for ``dw >= 0``, else -1."""
    return 1.0 if dw >= 0.0 else -1.0


@jit
def advance(s: Any, model: Any, force_cmd: float, dt: float) -> None:
    """The command held over the last ``dt`` through the actuator's first-order lag."""
    decay = math.exp(-dt / max(model.force_lag, 1e-9)) if dt > 0.0 else 1.0
    s.force = force_cmd + (s.force - force_cmd) * decay


@jit
def torque(s: Any, model: Any, clutch_state: int, w_e: float, w_m: float, t_i: float) -> float:
    """Eq. 3 for the clutch state on the bus [Nm, DBC sign]; ``t_i`` is the lock branch."""
    if clutch_state == LOCKED:
        return t_i
    if clutch_state == SLIPPING:
        return model.torque_per_newton * max(s.force, 0.0) * sgn(w_e - w_m)
    return 0.0


@jit
def _advance(st: np.ndarray, model: np.ndarray, force_cmd: float, dt: float) -> None:
    advance(st[0], model[0], force_cmd, dt)


@jit
def _torque(st: np.ndarray, model: np.ndarray, clutch_state: int, w_e: float, w_m: float,
            t_i: float) -> float:
    return torque(st[0], model[0], clutch_state, w_e, w_m, t_i)


class ClutchTorqueEstimate:
    """``advance(force_cmd, dt)`` each control step, then ``torque(...)`` (Eq. 3); ``st`` the
    state record (the ECU's own, when it is the ECU's)."""

    def __init__(self, model: ClutchModel, force: float = 0.0,
                 st: np.ndarray | None = None) -> None:
        self.model, self._model = model, params_record(model)
        self.st = record(STATE) if st is None else st
        if st is None:
            self.force = force

    @property
    def force(self) -> float:
        return float(self.st[0]["force"])

    @force.setter
    def force(self, value: float) -> None:
        self.st[0]["force"] = value

    def advance(self, force_cmd: float, dt: float) -> None:
        _advance(self.st, self._model, float(force_cmd), float(dt))

    def torque(self, clutch_state: int, w_e: float, w_m: float, t_i: float) -> float:
        return _torque(self.st, self._model, int(clutch_state), float(w_e), float(w_m),
                       float(t_i))
