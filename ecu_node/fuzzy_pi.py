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
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ecu_node.pi import PI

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
_PEAKS_KP = tuple(tuple(OUTPUT_PEAK[RULES_KP[e, de]] for de in INPUT_SETS) for e in INPUT_SETS)
_PEAKS_KI = tuple(tuple(OUTPUT_PEAK[RULES_KI[e, de]] for de in INPUT_SETS) for e in INPUT_SETS)


def memberships(x: float) -> list[tuple[int, float]]:
    """Non-zero memberships ``(set index, degree)`` of a normalised input (at most two)."""
    x = min(max(x, -UNIVERSE), UNIVERSE)
    pos = x + UNIVERSE
    i = min(int(pos), len(INPUT_SETS) - 2)
    frac = pos - i
    out = [(i, 1.0 - frac)] if frac < 1.0 else []
    if frac > 0.0:
        out.append((i + 1, frac))
    return out


def infer(e_n: float, de_n: float) -> tuple[float, float]:
    """``(K'_p, K'_i)`` in [0, 1] for normalised inputs: Eq. 24, product weights, height."""
    num_p = num_i = den = 0.0
    for i, mu_e in memberships(e_n):
        for j, mu_de in memberships(de_n):
            w = mu_e * mu_de  # the product of Eq. 24
            num_p += w * _PEAKS_KP[i][j]
            num_i += w * _PEAKS_KI[i][j]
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


def gains(p: FuzzyPiParams, e: float, de: float) -> tuple[float, float, float, float]:
    """``(K_p, K_i, K'_p, K'_i)`` for speed error ``e`` [rad/s] and its rate ``de``."""
    kp_n, ki_n = infer(UNIVERSE * e / p.e_full, UNIVERSE * de / p.de_full)
    return (p.kp_min + kp_n * (p.kp_max - p.kp_min), p.ki_min + ki_n * (p.ki_max - p.ki_min),
            kp_n, ki_n)


@dataclass
class FuzzyPI:
    """``step(w_target, w, dt) -> engine brake torque [Nm]``; ``.terms`` for telemetry."""

    params: FuzzyPiParams
    pi: PI = field(init=False)
    e_prev: float | None = None
    de: float = 0.0  # rad/s^2, filtered error rate
    terms: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = self.params
        self.pi = PI(p.kp_min, p.ki_min, p.u_min, p.u_max, p.integral_limit)

    def step(self, w_target: float, w: float, dt: float) -> float:
        p = self.params
        e = w_target - w  # Eq. 21
        if self.e_prev is not None and dt > 0.0:
            raw = (e - self.e_prev) / dt
            self.de += dt / (p.de_filter + dt) * (raw - self.de)
        self.e_prev = e
        self.pi.kp, self.pi.ki, kp_n, ki_n = gains(p, e, self.de)
        u = self.pi.step(e, dt)  # Eq. 20
        self.terms = {**self.pi.terms, "kp": self.pi.kp, "ki": self.pi.ki, "kp_norm": kp_n,
                      "ki_norm": ki_n, "e": e, "de": self.de}
        return u

    def reset(self) -> None:
        """A new synchronisation: empty integral, no error history."""
        self.pi.reset()
        self.e_prev = None
        self.de = 0.0
