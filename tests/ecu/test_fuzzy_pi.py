"""Fuzzy-adaptive PI (the paper's Eq. 20-24): the rule tables, the inference, the loop.

The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317, Tables 2 and 3.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ecu_node.fuzzy_pi import (
    INPUT_SETS,
    OUTPUT_PEAK,
    RULES_KI,
    RULES_KP,
    FuzzyPI,
    FuzzyPiParams,
    gains,
    infer,
    memberships,
)
from hevhil.compiled import params_record

# Tables 2 and 3 typed again from the paper, this time column by column: one line per e-dot
# label (the tables' columns; Table 3's header prints "e" there, they are e-dot as in Table 2),
# the rules listed for e = NB, NM, NS, ZO, PS, PM, PB down that column.
TABLE_2_BY_COLUMN = {
    "NB": "NB NB NS NS ZO ZO ZO",
    "NM": "NB NB NS ZO ZO ZO PS",
    "NS": "NB NS NS ZO ZO PS PS",
    "ZO": "NS NS ZO ZO PS PS PS",
    "PS": "NS ZO ZO PS PS PS PB",
    "PM": "ZO ZO PS PS PS PB PB",
    "PB": "ZO PS PS PS PB PB PB",
}
TABLE_3_BY_COLUMN = {
    "NB": "ZO ZO ZO NS NB NB NB",
    "NM": "ZO ZO PS PS NS NB NB",
    "NS": "ZO PS PS ZO NS NS NB",
    "ZO": "PS PS PS ZO NS NS NS",
    "PS": "PB PS PS ZO NS NS ZO",
    "PM": "PB PB PS PS NS ZO ZO",
    "PB": "PB PB PB PS ZO ZO ZO",
}
E_LABELS = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")


def by_cell(columns: dict[str, str]) -> dict[tuple[str, str], str]:
    """{(e label, e-dot label): output label} from the column-wise transcription."""
    return {(e, de): out for de, column in columns.items()
            for e, out in zip(E_LABELS, column.split(), strict=True)}


TABLE_2 = by_cell(TABLE_2_BY_COLUMN)
TABLE_3 = by_cell(TABLE_3_BY_COLUMN)
CELLS = [(name, e, de) for name in ("Table 2", "Table 3") for e in E_LABELS for de in E_LABELS]


def centre(label: str) -> float:
    return float(E_LABELS.index(label) - 3)


@pytest.mark.parametrize(("table", "e", "de"), CELLS,
                         ids=[f"{t.replace(' ', '')}-e{e}-de{de}" for t, e, de in CELLS])
def test_each_rule_cell_is_the_papers(table: str, e: str, de: str) -> None:
    """The code's table and, through the inference at the two set centres, the rule it fires."""
    expected = (TABLE_2 if table == "Table 2" else TABLE_3)[e, de]
    rules = RULES_KP if table == "Table 2" else RULES_KI
    assert rules[e, de] == expected
    kp_n, ki_n = infer(centre(e), centre(de))
    assert (kp_n if table == "Table 2" else ki_n) == OUTPUT_PEAK[expected]


def test_the_tables_have_the_papers_sets() -> None:
    assert INPUT_SETS == E_LABELS
    assert set(RULES_KP.values()) | set(RULES_KI.values()) == {"NB", "NS", "ZO", "PS", "PB"}
    assert len(RULES_KP) == len(RULES_KI) == 49
    assert [OUTPUT_PEAK[k] for k in ("NB", "NS", "ZO", "PS", "PB")] == [0.0, 0.25, 0.5, 0.75, 1.0]


def test_memberships_partition_unity_with_shoulders() -> None:
    for x in np.linspace(-5.0, 5.0, 101):
        assert_allclose(sum(d for _, d in memberships(float(x))), 1.0, rtol=1e-12)
    assert memberships(-7.0) == [(0, 1.0)]
    assert memberships(9.0) == [(6, 1.0)]


def test_inference_weights_rules_by_the_product_of_memberships() -> None:
    """Eq. 24's product, not min: e at 0.25 (ZO 0.75, PS 0.25), e-dot at 0.5 (ZO, PS 0.5 each).

    Table 2 fires (ZO,ZO) ZO, (ZO,PS) PS, (PS,ZO) PS, (PS,PS) PS: product weights 0.375, 0.375,
    0.125, 0.125 give 0.65625; min weights (0.5, 0.5, 0.25, 0.25) would give 0.6667.
    """
    kp_n, _ = infer(0.25, 0.5)
    assert_allclose(kp_n, 0.375 * 0.5 + (0.375 + 0.125 + 0.125) * 0.75, rtol=1e-12)


def _monotone(values: np.ndarray, sign: int) -> bool:
    return bool(np.all(sign * np.diff(values) >= -1e-12))


def _table_monotone(labels: list[str], sign: int) -> bool:
    peaks = np.array([OUTPUT_PEAK[x] for x in labels])
    return _monotone(peaks, sign)


GRID = np.linspace(-3.5, 3.5, 141)


def test_kp_surface_rises_with_e_and_e_dot_as_table_2_does() -> None:
    """Table 2 never falls along a row or down a column, nor may the surface."""
    assert all(_table_monotone([TABLE_2[e, de] for de in E_LABELS], 1) for e in E_LABELS)
    assert all(_table_monotone([TABLE_2[e, de] for e in E_LABELS], 1) for de in E_LABELS)
    surface = np.array([[infer(e, de)[0] for de in GRID] for e in GRID])
    assert all(_monotone(row, 1) for row in surface)
    assert all(_monotone(col, 1) for col in surface.T)


def test_ki_surface_is_monotone_where_table_3_is() -> None:
    """Table 3 rises along e-dot in every row but ZO and falls with e in columns NB, ZO, PB:
    the surface does the same on those lines (and between two such neighbouring rows), and
    is not monotone along the ZO row, where the table is not either."""
    rising_rows = [e for e in E_LABELS if _table_monotone([TABLE_3[e, d] for d in E_LABELS], 1)]
    falling_cols = [d for d in E_LABELS if _table_monotone([TABLE_3[e, d] for e in E_LABELS], -1)]
    assert rising_rows == ["NB", "NM", "NS", "PS", "PM", "PB"]
    assert falling_cols == ["NB", "ZO", "PB"]
    for e in rising_rows:
        assert _monotone(np.array([infer(centre(e), de)[1] for de in GRID]), 1), e
    for a, b in zip(rising_rows, rising_rows[1:], strict=False):
        if E_LABELS.index(b) == E_LABELS.index(a) + 1:  # between two neighbouring rows
            mid = 0.5 * (centre(a) + centre(b))
            assert _monotone(np.array([infer(mid, de)[1] for de in GRID]), 1), (a, b)
    for de in falling_cols:
        assert _monotone(np.array([infer(e, centre(de))[1] for e in GRID]), -1), de
    assert not _monotone(np.array([infer(0.0, de)[1] for de in GRID]), 1)


def params(**over: float) -> FuzzyPiParams:
    base = dict(kp_min=2.0, kp_max=10.0, ki_min=0.0, ki_max=20.0, e_full=30.0, de_full=300.0,
                de_filter=0.01, u_min=-45.0, u_max=800.0, integral_limit=5.0)
    base.update(over)
    return FuzzyPiParams(**base)


# (e [rad/s], e-dot [rad/s^2]) -> (K_p, K_i), worked by hand from Tables 2 and 3 with e_full =
# 30 rad/s and de_full = 300 rad/s^2 at the universe's edge (3), the output sets' peaks NB 0,
# NS 0.25, ZO 0.5, PS 0.75, PB 1 and Eq. 22-23 solved for the gains (K_p in 2-10, K_i in 0-20):
HAND_GAINS = [
    # e ZO, e-dot ZO: Table 2 (ZO, ZO) = ZO, Table 3 (ZO, ZO) = ZO
    (0.0, 0.0, 2.0 + 0.5 * 8.0, 0.5 * 20.0),
    # e 10 -> 1 = PS, e-dot -100 -> -1 = NS: Table 2 (PS, NS) = ZO; Table 3 (PS, NS) = NS
    (10.0, -100.0, 2.0 + 0.5 * 8.0, 0.25 * 20.0),
    # e 5 -> 0.5 (ZO 0.5, PS 0.5), e-dot ZO: Table 2 ZO and PS -> 0.625; Table 3 ZO and NS
    # -> 0.375
    (5.0, 0.0, 2.0 + 0.625 * 8.0, 0.375 * 20.0),
    # e 50 -> 5, past PB (the shoulder: PB 1), e-dot 10 -> 0.1 (ZO 0.9, PS 0.1): Table 2
    # (PB, ZO) = PS, (PB, PS) = PB -> 0.775; Table 3 (PB, ZO) = NS, (PB, PS) = ZO -> 0.275
    (50.0, 10.0, 2.0 + 0.775 * 8.0, 0.275 * 20.0),
]


@pytest.mark.parametrize(("e", "de", "kp", "ki"), HAND_GAINS)
def test_gains_by_hand_from_the_tables_and_eq_22_23(e: float, de: float, kp: float,
                                                    ki: float) -> None:
    got_kp, got_ki, _, _ = gains(params_record(params())[0], e, de)
    assert_allclose((got_kp, got_ki), (kp, ki), rtol=1e-12)


def test_error_is_target_minus_measured() -> None:
    """Eq. 21: an engine below its target gets positive torque, one above it negative."""
    below, above = FuzzyPI(params()), FuzzyPI(params())
    assert below.step(120.0, 80.0, 0.002) > 0.0 and below.terms["e"] == 40.0
    assert above.step(80.0, 120.0, 0.002) < 0.0 and above.terms["e"] == -40.0


def engine_run(drag_nm: float, seconds: float = 3.0) -> tuple[np.ndarray, list[float]]:
    """J_e dw/dt = T + T_c: the torque through the engine's 0.1 s lag, the target (the driven
    plate) 45 rad/s above the engine and rising at 10 rad/s^2, the clutch dragging the engine
    towards it with ``drag_nm`` (smoothed sign). Returns the errors and the Kp used."""
    j_e, dt, lag = 1.5, 0.002, 0.1
    ctl, w, torque = FuzzyPI(params(integral_limit=2.0)), 78.5, 0.0
    errors, kps = [], []
    for k in range(round(seconds / dt)):
        target = 123.5 + 10.0 * k * dt
        u = ctl.step(target, w, dt)
        torque += (u - torque) * (1.0 - math.exp(-dt / lag))
        w += dt * (torque + drag_nm * math.tanh((target - w) / 0.5)) / j_e
        errors.append(target - w)
        kps.append(ctl.terms["kp"])
    return np.array(errors), kps


@pytest.mark.parametrize(("drag_nm", "overshoot", "reach_s"), [(0.0, 2.0, 0.5), (60.0, 1.0, 0.4)])
def test_engine_meets_the_driven_plate_without_much_overshoot(drag_nm: float, overshoot: float,
                                                             reach_s: float) -> None:
    dt = 0.002
    errors, kps = engine_run(drag_nm)
    assert np.argmax(errors < 1.0) * dt < reach_s  # within 1 rad/s of the target this soon
    assert -np.min(errors) < overshoot  # the engine passes the target by less than this
    assert np.all(np.abs(errors[round(1.5 / dt):]) < 0.5)  # then follows the ramp
    # the first step: e far above PB, e-dot ZO: Table 2 (PB, ZO) = PS, K'_p = 0.75
    assert kps[0] == pytest.approx(2.0 + 0.75 * (10.0 - 2.0))
    assert 2.0 <= min(kps) <= max(kps) <= 10.0


def test_integral_clamped_and_output_clamped() -> None:
    ctl = FuzzyPI(params(u_max=100.0, integral_limit=2.0, ki_min=5.0))
    for _ in range(2000):
        assert ctl.step(300.0, 0.0, 0.002) <= 100.0
    assert ctl.pi.integral <= 2.0
