"""Group-preserving integrators (the paper's Eq. 17-19) on the compliant-shaft model of Eq. 16/18.

The model: the motor side of the driveline behind its shaft,
``J_m x' = T_m - T_c - (k_s theta_s + b_s (x/i - w_w)) / i`` and ``theta_s' = x/i - w_w``,
with a varying motor torque and clutch torque, so the solution is no simple exponential.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from numba import njit
from numpy.testing import assert_allclose

from ecu_node.gp_rk4 import (
    gp_rk4_integrate,
    gp_rk4_scalar_of,
    gp_rk4_stages,
    gp_rk4_step,
    gps_cayley_step,
)

J_M, RATIO, K_S, B_S, W_W = 0.8, 11.074, 20000.0, 300.0, 11.0


@njit
def torques(t: float) -> tuple[float, float]:
    """Motor torque and clutch drag on the driven plate [Nm] (slipping, rising)."""
    return 380.0 + 60.0 * math.sin(9.0 * t), -40.0 - 120.0 * t


def shaft_model(y: np.ndarray, t: float) -> np.ndarray:
    """Eq. 16 with theta_s as the second state: (x', theta_s')."""
    x, theta = y
    t_m, t_c = torques(t)
    shaft = K_S * theta + B_S * (x / RATIO - W_W)
    return np.array([(t_m + t_c - shaft / RATIO) / J_M, x / RATIO - W_W])


def classic_rk4(y: np.ndarray, t1: float, n: int) -> np.ndarray:
    """The reference: classical RK4 (not the scheme under test) at a fine step."""
    h = t1 / n
    for k in range(n):
        t = k * h
        k1 = shaft_model(y, t)
        k2 = shaft_model(y + h / 2 * k1, t + h / 2)
        k3 = shaft_model(y + h / 2 * k2, t + h / 2)
        k4 = shaft_model(y + h * k3, t + h)
        y = y + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6
    return y


Y0 = np.array([122.5, 0.19])  # 1170 r/min, the twist that carries ~380 Nm at the motor
T1 = 0.4


def test_order_of_accuracy_is_four_on_the_shaft_model() -> None:
    reference = classic_rk4(Y0, T1, 40000)
    steps = np.array([64, 128, 256, 512])
    errors = np.array([np.max(np.abs(gp_rk4_integrate(Y0, shaft_model, 0.0, T1, int(n))[0]
                                     - reference)) for n in steps])
    order = np.polyfit(np.log(T1 / steps), np.log(errors), 1)[0]
    assert 3.7 <= order <= 4.3, f"measured order {order:.2f}, errors {errors}"


def test_the_augmented_state_stays_on_the_cone() -> None:
    """X = (x, X^0) is carried by the group, never renormalised: |x| = X^0 to rounding."""
    y, x0 = Y0.copy(), float(np.linalg.norm(Y0))
    h = 0.002
    for k in range(2000):
        _, _, points = gp_rk4_stages(y, shaft_model, k * h, h, x0)
        y, x0 = gp_rk4_step(y, shaft_model, k * h, h, x0)
        assert_allclose(np.linalg.norm(y), x0, rtol=1e-12)
    assert len(points) == 4  # Eq. 17's four points


THETA0 = float(Y0[1])


@njit
def motor_slope(x: float, t: float, ctx: tuple[float]) -> float:
    """Eq. 18's scalar slope, theta_s a function of time along its rate ctx[0] (as the ECU
    uses it)."""
    t_m, t_c = torques(t)
    shaft = K_S * (THETA0 + ctx[0] * t) + B_S * (x / RATIO - W_W)
    return (t_m + t_c - shaft / RATIO) / J_M


gp_rk4_scalar = gp_rk4_scalar_of(motor_slope)


def motor_zeta(theta_rate: float) -> Callable[[float, float], float]:
    """The same slope as a function of (x, t), for the general scheme."""
    return lambda x, t: motor_slope(x, t, (theta_rate,))


@pytest.mark.parametrize("h", [0.002, 0.007, 0.05])
def test_scalar_closed_form_is_the_general_scheme(h: float) -> None:
    zeta = motor_zeta(0.02)
    general = gp_rk4_step(np.array([Y0[0]]), lambda x, t: np.array([zeta(float(x[0]), t)]),
                          0.1, h)[0][0]
    closed, _ = gp_rk4_scalar(float(Y0[0]), (0.02,), 0.1, h)
    assert_allclose(closed, general, rtol=1e-13)


def test_scalar_scheme_is_fourth_order_on_eq_18() -> None:
    zeta = (0.02,)
    fine = float(Y0[0])
    n_ref = 20000
    for k in range(n_ref):
        fine, _ = gp_rk4_scalar(fine, zeta, k * T1 / n_ref, T1 / n_ref)
    errors = []
    steps = (8, 16, 32, 64)
    for n in steps:
        x = float(Y0[0])
        for k in range(n):
            x, _ = gp_rk4_scalar(x, zeta, k * T1 / n, T1 / n)
        errors.append(abs(x - fine))
    order = np.polyfit(np.log(T1 / np.array(steps)), np.log(errors), 1)[0]
    assert 3.7 <= order <= 4.3, f"measured order {order:.2f}, errors {errors}"


def test_regulation_coefficients_tend_to_eq_17s_points() -> None:
    """lambda_{k,1} = tau / (1 - tau zeta_1 / (2 x_k)); all three -> (tau, tau, h) as h -> 0.

    Each stage point is ``x_k cay(z)`` with ``z = c g``, ``g`` a slope over the state
    (``zeta / x``, corrected by ``1 - z^2 / 4``). To first order in ``z``, ``lambda / c - 1`` is
    ``z_1 / 2`` for the first, ``-z_1 / 2`` for the second (the same size, the other sign) and
    ``-z_2 + z_3 / 2 = tau (g_3 - g_2)``, of second order, for the third. The second-order
    remainders here are about 0.5 h^2 (the slope's rate over the state: the motor torque's
    9 rad/s sine), held below h^2."""
    zeta = motor_zeta(0.02)
    x = float(Y0[0])
    for h in (0.01, 0.001, 0.0001):
        _, lam = gp_rk4_scalar(x, (0.02,), 0.0, h)
        tau = h / 2
        # (rounding: lambda is (point - x) / zeta, a difference of about z x, z ~ h zeta / x)
        assert_allclose(lam[0], tau / (1.0 - tau * zeta(x, 0.0) / (2.0 * x)), rtol=1e-9)
        dev = np.array(lam) / np.array([tau, tau, h]) - 1.0
        assert abs(dev[0]) == pytest.approx(tau * abs(zeta(x, 0.0)) / (2.0 * abs(x)), rel=h)
        assert abs(dev[1] + dev[0]) <= h * h
        assert abs(dev[2]) <= h * h


@njit
def _identity(x: float, t: float, ctx: tuple[()]) -> float:
    return x


@njit
def _fast_decay(x: float, t: float, ctx: tuple[()]) -> float:
    return -100.0 * x


def test_zero_state_and_oversized_steps_are_rejected() -> None:
    with pytest.raises(ValueError, match="non-zero"):
        gp_rk4_step(np.zeros(2), shaft_model, 0.0, 0.1)
    with pytest.raises(ValueError, match="non-zero"):
        gp_rk4_scalar_of(_identity)(0.0, (), 0.0, 0.1)
    with pytest.raises(ValueError, match="too large"):  # the step would flip the state's sign
        gp_rk4_scalar_of(_fast_decay)(1.0, (), 0.0, 0.05)


def test_cayley_step_keeps_the_null_cone() -> None:
    rng = np.random.default_rng(7)
    x = rng.normal(size=3)
    x0 = float(np.linalg.norm(x))
    for k in range(500):
        f = np.array([-x[1], x[0], -0.2 * x[2]]) + 0.1 * math.sin(0.01 * k)
        x, x0 = gps_cayley_step(x, f, 0.01, x0)
        assert_allclose(np.linalg.norm(x), x0, rtol=1e-12)


def test_cayley_step_is_first_order_consistent() -> None:
    # x' = -x in R^2: one small step matches x e^{-h} to O(h^2).
    x = np.array([1.0, 2.0])
    for h in (1e-2, 1e-3):
        x1, _ = gps_cayley_step(x, -x, h)
        assert np.max(np.abs(x1 - x * math.exp(-h))) < 2 * h * h * np.linalg.norm(x)


def test_cayley_step_rejects_oversized_step() -> None:
    with pytest.raises(ValueError, match="too large"):
        gps_cayley_step(np.array([1.0]), np.array([10.0]), 1.0)
