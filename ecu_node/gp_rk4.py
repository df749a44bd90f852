"""Group-preserving integrators on the Minkowski null cone (the paper's Eq. 17-19).

The paper (Applied Sciences 2022, 12(16), 8317, Section 3.1.2): "The differential equations
representing a nonlinear system can be converted into a Lie algebra in the augmented space of
Minkowski. By using a group-preserving scheme with Cayley transformation and Pade approximation,
the augmented state points can be updated to lie on the cone", and the Runge-Kutta method
"guarantees an accuracy of O(h^4)".

For ``x' = f(x, t)`` in R^n the augmented state ``X = (x, X^0)`` with ``X^0 = |x|`` obeys the
linear-looking ``X' = A X``, ``A = [[0, f/X^0], [f^T/X^0, 0]]``, an element of so(n, 1); the
Cayley map ``cay(O) = (I - O/2)^-1 (I + O/2)`` takes so(n, 1) into the group SO(n, 1), which
maps the null cone ``|x| = X^0`` onto itself. The schemes:

* :func:`gps_cayley_step`: the first-order scheme, ``x_{k+1} = x_k + eta_k f_k``.
* :func:`gp_rk4_step`: a fourth-order group-preserving Runge-Kutta (Runge-Kutta-Munthe-Kaas on
  the Cayley map): classical RK4 on the Lie-algebra ODE ``O' = dcay^-1_O(A(cay(O) X_k))``,
  ``dcay^-1_O(A) = (I - O/2) A (I + O/2)``, then ``X_{k+1} = cay(O) X_k``. Its four stage points
  are Eq. 17's points on the cone (Cayley images, with the ``lambda_k`` below in place of Eq.
  17's ``tau, tau, h``), and ``zeta`` at them gives Eq. 19's four slopes; but the update does
  not weight those slopes as classical RK4 does: each enters as the generator ``f / X^0``
  corrected by ``dcay^-1`` (for a scalar state the factor ``1 - z_i^2 / 4``), and the sum acts
  through the Cayley map.
* :func:`gp_rk4_scalar`: the same scheme for a scalar state (the paper's: the motor speed),
  in closed form.

The paper leaves the regulation coefficients ``lambda_k`` of Eq. 19 open ("the regulation
coefficients for the corresponding slope values"). Here they are what the group makes of the
stage points: for a scalar state ``x_k + lambda_{k,1} zeta_1`` is ``cay(tau A_1) X_k``, which
gives ``lambda_{k,1} = tau / (1 - tau zeta_1 / (2 x_k))``; :func:`gp_rk4_scalar` returns
all three. They tend to Eq. 17's ``tau, tau, h`` as ``h -> 0``.

The state must not be zero (the cone's vertex, where ``A`` does not exist).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hevhil.compiled import jit

FloatArray = NDArray[np.float64]
Field = Callable[[FloatArray, float], FloatArray]  # f(x, t) -> dx/dt


def gps_cayley_step(
    x: FloatArray, f_value: FloatArray, h: float, x0: float | None = None
) -> tuple[FloatArray, float]:
    """One first-order Cayley group-preserving step; returns ``(x_{k+1}, X^0_{k+1})``.

    ``x0`` is the cone component ``X^0_k`` (defaults to ``|x_k|``, a state on the cone).
    """
    x = np.asarray(x, dtype=float)
    f = np.asarray(f_value, dtype=float)
    norm2 = float(x @ x)
    if norm2 == 0.0:
        raise ValueError("gps_cayley_step: x must be non-zero (|x| = 0 is the cone's vertex)")
    xn = math.sqrt(norm2) if x0 is None else float(x0)
    fx = float(f @ x)
    ff = float(f @ f)
    denom = 4.0 * xn * xn - h * h * ff
    if denom <= 0.0:
        raise ValueError(f"gps_cayley_step: step h={h} too large (4|x|^2 <= h^2 |f|^2)")
    # Cayley map G = I + a A + b A^2 (A^3 = (|f|/X^0)^2 A), applied to X = (x, X^0).
    a = 4.0 * h * xn * xn / denom
    b = 2.0 * h * h * xn * xn / denom
    eta = a + b * fx / (xn * xn)  # = (4h|x|^2 + 2h^2 f.x) / (4|x|^2 - h^2|f|^2)
    x_next = x + eta * f
    x0_next = xn + (a * fx + b * ff) / xn
    return x_next, x0_next


def _generator(f: Field, big_x: FloatArray, t: float) -> FloatArray:
    """``A(X, t)`` in so(n, 1) for the augmented point ``X = (x, X^0)``."""
    n = big_x.size - 1
    x0 = big_x[n]
    if x0 == 0.0:
        raise ValueError("gp_rk4_step: the state reached the cone's vertex (x = 0)")
    b = np.asarray(f(big_x[:n], t), dtype=float) / x0
    a = np.zeros((n + 1, n + 1))
    a[:n, n] = b
    a[n, :n] = b
    return a


def _cayley_apply(omega: FloatArray, big_x: FloatArray) -> FloatArray:
    """``cay(omega) X = (I - omega/2)^-1 (I + omega/2) X`` without forming the inverse."""
    half = 0.5 * omega
    solved = np.linalg.solve(np.eye(omega.shape[0]) - half, big_x + half @ big_x)
    return np.asarray(solved, dtype=np.float64)


def _dcay_inv(omega: FloatArray, a: FloatArray) -> FloatArray:
    """``dcay^-1_omega(a) = (I - omega/2) a (I + omega/2)``."""
    half = 0.5 * omega
    eye = np.eye(omega.shape[0])
    return (eye - half) @ a @ (eye + half)


def gp_rk4_stages(x: FloatArray, f: Field, t: float, h: float,
                  x0: float | None = None) -> tuple[FloatArray, float, list[FloatArray]]:
    """One group-preserving RK4 step in R^n: ``(x_{k+1}, X^0_{k+1}, the four stage points)``."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    if not np.any(x):
        raise ValueError("gp_rk4_step: x must be non-zero (|x| = 0 is the cone's vertex)")
    big_x = np.append(x, math.sqrt(float(x @ x)) if x0 is None else float(x0))
    tau = 0.5 * h
    slopes = [_generator(f, big_x, t)]
    stages = [big_x]
    for coeff in (tau, tau, h):  # Eq. 17's tau, tau, h
        omega = coeff * slopes[-1]
        point = _cayley_apply(omega, big_x)
        stages.append(point)
        slopes.append(_dcay_inv(omega, _generator(f, point, t + coeff)))
    k1, k2, k3, k4 = slopes
    big_next = _cayley_apply(h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4), big_x)
    n = x.size
    return big_next[:n], float(big_next[n]), [s[:n] for s in stages]


def gp_rk4_step(x: FloatArray, f: Field, t: float, h: float,
                x0: float | None = None) -> tuple[FloatArray, float]:
    """One group-preserving RK4 step of ``x' = f(x, t)``; returns ``(x_{k+1}, X^0_{k+1})``."""
    x_next, x0_next, _ = gp_rk4_stages(x, f, t, h, x0)
    return x_next, x0_next


def gp_rk4_integrate(x: FloatArray, f: Field, t0: float, t1: float,
                     n_steps: int) -> tuple[FloatArray, float]:
    """From ``t0`` to ``t1`` in ``n_steps`` equal steps (times as ``t0 + k h``), X^0 carried."""
    h = (t1 - t0) / n_steps
    x = np.atleast_1d(np.asarray(x, dtype=float))
    x0 = math.sqrt(float(x @ x))
    for k in range(n_steps):
        x, x0 = gp_rk4_step(x, f, t0 + k * h, h, x0)
    return x, x0


@jit
def _cay(z: float) -> float:
    """The Cayley map of so(1, 1) acting on its cone ray: ``(1 + z/2) / (1 - z/2)``.

    For ``|z| >= 2`` the image leaves the group's identity component (it would swap the
    cone's two halves, the state changing sign): the step is too large.
    """
    if abs(z) >= 2.0:
        raise ValueError("gp_rk4_scalar: step too large (Cayley argument |z| >= 2)")
    return (1.0 + 0.5 * z) / (1.0 - 0.5 * z)


def gp_rk4_scalar_of(zeta: Callable[[float, float, Any], float]
                     ) -> Callable[[float, Any, float, float], tuple[float, tuple[float, ...]]]:
    """:func:`gp_rk4_step` for a scalar state in closed form, compiled with the slope
    ``zeta(x, t, ctx)`` bound in (a function passed as an argument would keep the compiled
    code off the disk cache): ``scheme(x, ctx, t, h) -> (x_{k+1}, lambda_k)``.

    On the cone ray of ``x`` every element of so(1, 1) acts as a number, so the scheme is
    arithmetic: ``g_i = zeta_i / x_i``, stage points ``x_k cay(z_i)``, the slopes corrected by
    ``dcay^-1``, ``(1 - z_i^2 / 4)``. This is what the ECU runs every 2 ms (compiled; the
    general path costs about 90 us there); a test holds the two to rounding. ``lambda_k`` are
    Eq. 19's regulation coefficients of this step.
    """

    @jit
    def gp_rk4_scalar(x: float, ctx: Any, t: float, h: float
                      ) -> tuple[float, tuple[float, float, float]]:
        if x == 0.0:
            raise ValueError("gp_rk4_scalar: x must be non-zero (the cone's vertex)")
        tau = 0.5 * h
        zeta1 = zeta(x, t, ctx)
        slope = zeta1 / x  # g_1 (dcay^-1 at 0 is the identity)
        total = slope
        lambdas = [0.0, 0.0, 0.0]
        prev_zeta = zeta1
        for i in range(3):  # Eq. 17's tau, tau, h with RK4's weights 2, 2, 1
            coeff, weight = (h, 1.0) if i == 2 else (tau, 2.0)
            z = coeff * slope
            point = x * _cay(z)
            lambdas[i] = (point - x) / prev_zeta if prev_zeta != 0.0 else coeff
            prev_zeta = zeta(point, t + coeff, ctx)
            slope = prev_zeta / point * (1.0 - 0.25 * z * z)
            total += weight * slope
        return x * _cay(h / 6.0 * total), (lambdas[0], lambdas[1], lambdas[2])

    return gp_rk4_scalar
