"""Case III engine-speed controller: the fuzzy-adaptive PI of the paper's Section 3.2.

The paper ("A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317), Eq. 20-24 and Tables 2-3:

* Eq. 20-21: ``u = K_p e + K_i integral(e)``, ``e = w_e_cmd - w_e`` (target minus measured).
  Eq. 20 prints the integral's limits as "from t to 0"; it is read as from 0 to t.
* Eq. 22-23: the gains are normalised, ``K'_p = (K_p - K_p_min) / (K_p_max - K_p_min)`` and the
  same for ``K_i``, so ``K'_p, K'_i`` lie in [0, 1], over the five sets {NB, NS, ZO, PS, PB}.
  The controller goes the other way: ``K_p = K_p_min + K'_p (K_p_max - K_p_min)``.
* The inputs ``e`` and ``e-dot`` over the seven sets {NB, NM, NS, ZO, PS, PM, PB}.
* Tables 2 and 3: the rules, typed below row by row as the paper prints them (rows ``e``,
  columns ``e-dot``; a test holds them cell by cell against a second, column-wise typing).
  Table 3's column header repeats "e"; its columns are ``e-dot``, as in Table 2.
* Eq. 24: height defuzzification with the product of the two input memberships as each rule's
  weight, ``y = sum(y^n F_1^n F_2^n) / sum(F_1^n F_2^n)``, ``y^n`` the output singletons.

Choices the paper leaves open (Figs. 7 and 8 show the membership functions but the text does
not give them numerically):

* inputs: seven triangles centred at -3..3 on a normalised universe, unit spacing, shoulders
  at the ends (beyond the universe an input is fully NB or PB); ``e`` and ``e-dot`` are mapped
  onto it by full-scale values from controllers.yaml;
* outputs: with the height method only the sets' peaks count; NB, NS, ZO, PS, PB peak at
  0, 0.25, 0.5, 0.75 and 1 (evenly over [0, 1]);
* ``e-dot`` is the backward difference of ``e`` through a first-order low-pass, because the
  engine speed arrives in 0.25 r/min steps every 2 ms (one step alone is 13 rad/s^2);
* the integral is clamped and frozen while the torque saturates (the paper names integral
  saturation as what the adaptation should avoid, but gives no limit of its own).

The inference and the step are compiled kernels on records (`hevhil.compiled`), as the other
laws are.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ecu_node.pi import pi_step
from hevhil.compiled import RecordView, f8, fields, jit, params_record, record

INPUT_SETS = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")
OUTPUT_SETS = ("NB", "NS", "ZO", "PS", "PB")
OUTPUT_PEAK = {label: i / (len(OUTPUT_SETS) - 1) for i, label in enumerate(OUTPUT_SETS)}
UNIVERSE = 3.0  # the input universe is [-3, 3], one unit per set

# Table 2 (K'_p) and Table 3 (K'_i) of the paper. Rows: e = NB..PB; columns: e-dot = NB..PB.
TABLE_2_KP = (
    "NB NB NB NS NS ZO ZO",
    "NB NB NS NS ZO ZO PS",
    "NS NS NS ZO ZO PS PS",
    "NS ZO ZO ZO PS PS PS",
    "ZO ZO ZO PS PS PS PB",
    "ZO ZO PS PS PS PB PB",
    "ZO PS PS PS PB PB PB",
)
TABLE_3_KI = (
    "ZO ZO ZO PS PB PB PB",
    "ZO ZO PS PS PS PB PB",
    "ZO PS PS PS PS PS PB",
    "NS PS ZO ZO ZO PS PS",
    "NB NS NS NS NS NS ZO",
    "NB NB NS NS NS ZO ZO",
    "NB NB NB NS ZO ZO ZO",
)


def rule_table(rows: tuple[str, ...]) -> dict[tuple[str, str], str]:
    """``{(e label, e-dot label): output label}`` from a table typed row by row."""
    return {(e, de): out for e, row in zip(INPUT_SETS, rows, strict=True)
            for de, out in zip(INPUT_SETS, row.split(), strict=True)}


RULES_KP = rule_table(TABLE_2_KP)
RULES_KI = rule_table(TABLE_3_KI)
# the output peaks per (e, e-dot) cell, as the compiled inference reads them
_PEAKS_KP = np.array([[OUTPUT_PEAK[RULES_KP[e, de]] for de in INPUT_SETS] for e in INPUT_SETS])
_PEAKS_KI = np.array([[OUTPUT_PEAK[RULES_KI[e, de]] for de in INPUT_SETS] for e in INPUT_SETS])
TERMS = ("p", "i", "ff", "saturated", "kp", "ki", "kp_norm", "ki_norm", "e", "de")
# the integral of Eq. 20, the last error (NaN: none yet), the filtered error rate [rad/s^2],
# the last step's terms and whether there was one
STATE = np.dtype([*fields("integral", "e_prev", "de"), ("terms", f8, (len(TERMS),)),
                  ("stepped", f8)])


@jit
def _memberships(x: float) -> tuple[int, float, int, float, int]:
    """(set, degree, next set, degree, how many of the two are non-zero) of a normalised
    input: seven triangles, shoulders at the ends."""
    x = min(max(x, -UNIVERSE), UNIVERSE)
    pos = x + UNIVERSE
    i = min(int(pos), len(INPUT_SETS) - 2)
    frac = pos - i
    if frac >= 1.0:
        return i + 1, frac, i + 1, frac, 1
    if frac > 0.0:
        return i, 1.0 - frac, i + 1, frac, 2
    return i, 1.0 - frac, i, 1.0 - frac, 1


def memberships(x: float) -> list[tuple[int, float]]:
    """Non-zero memberships ``(set index, degree)`` of a normalised input (at most two)."""
    i, a, j, b, n = _memberships(float(x))
    return [(i, a), (j, b)][:n]


@jit
def infer(e_n: float, de_n: float) -> tuple[float, float]:
    """``(K'_p, K'_i)`` in [0, 1] for normalised inputs: Eq. 24, product weights, height."""
    num_p = num_i = den = 0.0
    ie0, me0, ie1, me1, ne = _memberships(e_n)
    id0, md0, id1, md1, nd = _memberships(de_n)
    for a in range(ne):
        i, mu_e = (ie0, me0) if a == 0 else (ie1, me1)
        for b in range(nd):
            j, mu_de = (id0, md0) if b == 0 else (id1, md1)
            w = mu_e * mu_de  # the product of Eq. 24
            num_p += w * _PEAKS_KP[i, j]
            num_i += w * _PEAKS_KI[i, j]
            den += w
    return num_p / den, num_i / den


@dataclass(frozen=True)
class FuzzyPiParams:
    kp_min: float  # Nm s/rad, K_p_min of Eq. 22
    kp_max: float  # Nm s/rad, K_p_max
    ki_min: float  # Nm/rad, K_i_min of Eq. 23
    ki_max: float  # Nm/rad, K_i_max
    e_full: float  # rad/s, speed error that maps to the edge of the universe (PB)
    de_full: float  # rad/s^2, error rate that maps to PB
    de_filter: float  # s, low-pass time constant on the error rate
    u_min: float  # Nm, engine brake torque range
    u_max: float  # Nm
    integral_limit: float  # rad, bound on the error integral


@jit
def gains(p: Any, e: float, de: float) -> tuple[float, float, float, float]:
    """``(K_p, K_i, K'_p, K'_i)`` for speed error ``e`` [rad/s] and its rate ``de`` (p: the
    FuzzyPiParams record)."""
    kp_n, ki_n = infer(UNIVERSE * e / p.e_full, UNIVERSE * de / p.de_full)
    return (p.kp_min + kp_n * (p.kp_max - p.kp_min), p.ki_min + ki_n * (p.ki_max - p.ki_min),
            kp_n, ki_n)


@jit
def fuzzy_step(s: Any, p: Any, w_target: float, w: float, dt: float) -> float:
    """The engine brake torque [Nm] that brings ``w`` to ``w_target``: Eq. 20-24."""
    e = w_target - w  # Eq. 21
    if not np.isnan(s.e_prev) and dt > 0.0:
        raw = (e - s.e_prev) / dt
        s.de += dt / (p.de_filter + dt) * (raw - s.de)
    s.e_prev = e
    kp, ki, kp_n, ki_n = gains(p, e, s.de)
    u, s.integral, p_term, i_term, saturated = pi_step(
        kp, ki, p.u_min, p.u_max, p.integral_limit, s.integral, e, dt, 0.0)  # Eq. 20
    t = s.terms
    t[0], t[1], t[2], t[3], t[4] = p_term, i_term, 0.0, saturated, kp
    t[5], t[6], t[7], t[8], t[9] = ki, kp_n, ki_n, e, s.de
    s.stepped = 1.0
    return u


@jit
def fuzzy_reset(s: Any) -> None:
    """A new synchronisation: empty integral, no error history."""
    s.integral, s.e_prev, s.de = 0.0, np.nan, 0.0


@jit
def _step(st: np.ndarray, pr: np.ndarray, w_target: float, w: float, dt: float) -> float:
    return fuzzy_step(st[0], pr[0], w_target, w, dt)


@jit
def _reset(st: np.ndarray) -> None:
    fuzzy_reset(st[0])


def fresh() -> np.ndarray:
    st = record(STATE)
    st[0]["e_prev"] = np.nan
    return st


class FuzzyPI:
    """``step(w_target, w, dt) -> engine brake torque [Nm]``; ``.terms`` for telemetry; ``st``
    the state record (the ECU's own, when it is the ECU's)."""

    def __init__(self, params: FuzzyPiParams, st: np.ndarray | None = None) -> None:
        self.params, self.pr = params, params_record(params)
        self.st = fresh() if st is None else st

    @property
    def pi(self) -> RecordView:
        """The PI's integral (``.pi.integral``)."""
        return RecordView(self.st[0], ("e_prev",))

    @property
    def de(self) -> float:
        return float(self.st[0]["de"])

    @property
    def terms(self) -> dict[str, float]:
        rec = self.st[0]
        if not rec["stepped"]:
            return {}
        return {name: float(v) for name, v in zip(TERMS, rec["terms"], strict=True)}

    def step(self, w_target: float, w: float, dt: float) -> float:
        return _step(self.st, self.pr, float(w_target), float(w), float(dt))

    def reset(self) -> None:
        _reset(self.st)
