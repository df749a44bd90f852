"""SMC (the paper's Eq. 12-14) and GP-SMC (Eq. 16-19) on small test drivelines (not the plant).

The paper: "A Novel Coordinated Control Strategy for Parallel Hybrid Electric Vehicles during
Clutch Slipping Process", Applied Sciences 2022, 12(16), 8317.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ecu_node.delay_compensation import CompensationParams
from ecu_node.gp_smc import GpSlidingModeController, GpSmcParams
from ecu_node.smc import (
    MotorInputs,
    SlidingModeController,
    SmcParams,
    SurfaceParams,
    theta,
    torque_limit,
)

RATIO = 2.26 * 4.9
MASS, R_W, J_M, J_E, J_W = 15000.0, 0.5, 0.8, 1.5, 70.0
J_WHEEL = J_W + MASS * R_W**2  # the vehicle's inertia at the wheels
K_S, B_S = 20000.0, 300.0
DT = 0.002
SURFACE = SurfaceParams(k=1.0, alpha=3.33, chi=150.0, sigma=1.0)


def compensation(enabled: bool) -> CompensationParams:
    return CompensationParams(enabled=enabled, horizon=0.007, motor_lag=0.005, rate_filter=0.02)


def smc_params(compensated: bool = False, **over: float) -> SmcParams:
    base = dict(surface=SURFACE, j_m=J_M, j_e=J_E, j_w=J_WHEEL, ratio=RATIO, b_m=0.0, b_w=0.0,
                t_max=850.0, p_max=95e3, compensation=compensation(compensated))
    base.update(over)
    return SmcParams(**base)


def gp_params(step: float = DT, compensated: bool = False, **over: float) -> GpSmcParams:
    return GpSmcParams(smc=smc_params(compensated, **over), k_s=K_S, b_s=B_S, step=step)


def road_torque(v: float) -> float:
    """Rolling + aero torque at the wheels [Nm] at vehicle speed v [m/s]."""
    return (MASS * 9.81 * 0.008 + 0.5 * 1.2 * 4.5 * v * v) * R_W


def inputs(x: float, t: float, **over: float) -> MotorInputs:
    a = 0.46  # m/s^2 along the cycle
    x_d_rate = a / R_W * RATIO
    base = dict(x=x, x_d=120.0 + x_d_rate * t, x_d_rate=x_d_rate, t=t, t_c=-80.0,
                w_w=x / RATIO, t_load=road_torque(x / RATIO * R_W))
    base.update(over)
    return MotorInputs(**base)


@pytest.mark.parametrize(("x0", "x_d0"), [(121.3, 120.0), (118.0, 120.0), (120.0, 120.0)])
def test_m0_puts_the_state_on_the_surface_at_the_slip_start(x0: float, x_d0: float) -> None:
    smc, gp = SlidingModeController(smc_params()), GpSlidingModeController(gp_params())
    smc.reset(x0, x_d0)
    gp.reset(x0, x_d0, 10.0, 300.0)
    for surface in (smc.surface, gp.surface):
        assert surface.m0 == pytest.approx(SURFACE.k * (x0 - x_d0))
        assert surface.s(x0, x_d0, 0.0) == 0.0
    # ... and S = 0 means x on x* = x_d + (x0 - x_d0) exp(-alpha t)
    t = 0.4
    x_star = 125.0 + (x0 - x_d0) * math.exp(-SURFACE.alpha * t)
    assert smc.surface.s(x_star, 125.0, t) == pytest.approx(0.0, abs=1e-12)


def test_every_term_of_eq_13() -> None:
    p = smc_params(b_m=0.7, b_w=12.0)
    smc = SlidingModeController(p)
    smc.reset(121.0, 120.0)  # M0 = 1 rad/s
    m = inputs(121.4, 0.2, t_c=-95.0, w_w=10.9, t_load=700.0)
    u = smc.step(m, DT)
    k, alpha, chi, sigma = SURFACE.k, SURFACE.alpha, SURFACE.chi, SURFACE.sigma
    lagrange = 1.0 * math.exp(-alpha * 0.2)  # M0 exp(-alpha t)
    x_star_rate = m.x_d_rate - lagrange * alpha / k
    s = k * (m.x - m.x_d) - lagrange
    expected = {
        "J_m x_d'": J_M * m.x_d_rate,
        "-(J_m/k) M0 alpha exp(-alpha t)": -J_M / k * lagrange * alpha,
        "b_m x": 0.7 * m.x,
        "-T_c": 95.0,
        "-d": 0.0,
        "wheel side": (J_WHEEL * x_star_rate / RATIO + 12.0 * 10.9 + 700.0) / RATIO,
        "-chi theta(s)": -chi * s / (abs(s) + sigma),
    }
    for name, value in expected.items():
        assert smc.terms[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name
    assert u == pytest.approx(sum(expected.values()), rel=1e-12)
    assert smc.s == pytest.approx(s)


def test_locked_the_engine_turns_with_the_motor() -> None:
    smc = SlidingModeController(smc_params())
    smc.reset(121.0, 120.0)
    free, locked = (smc.step(inputs(121.0, 0.1, locked=flag), DT) for flag in (False, True))
    rate = inputs(121.0, 0.1).x_d_rate - math.exp(-SURFACE.alpha * 0.1) * SURFACE.alpha
    assert locked - free == pytest.approx(J_E * rate, rel=1e-9)


def test_theta_is_a_bounded_continuous_sign() -> None:
    s = np.linspace(-20.0, 20.0, 4001)
    values = np.array([theta(float(v), 0.5) for v in s])
    assert np.all(np.abs(values) < 1.0) and np.all(np.diff(values) > 0)
    assert theta(0.0, 0.5) == 0.0 and theta(100.0, 0.5) > 0.99


def test_smc_never_exceeds_the_motor_limits() -> None:
    smc = SlidingModeController(smc_params(t_max=300.0, p_max=36e3))
    smc.reset(100.0, 120.0)
    for k in range(200):
        m = inputs(100.0 + 0.1 * k, k * DT, t_c=-600.0)
        u = smc.step(m, DT)
        assert abs(u) <= torque_limit(300.0, 36e3, m.x) + 1e-9
    assert smc.terms["saturated"] == 1.0


@dataclass
class Driveline:
    """Motor | compliant shaft | vehicle, the clutch torque an input; motor torque through a
    first-order lag (0 = none). Integrated with RK4 at a quarter of the control step."""

    x: float  # motor speed
    theta: float  # shaft twist
    w_w: float  # wheel speed
    lag: float = 0.005
    t_m: float = 0.0
    rigid: bool = False  # True: the shaft infinitely stiff (the SMC's own model)

    def accelerations(self, state: np.ndarray, t_m: float, t_c: float) -> np.ndarray:
        x, th, w = state
        if self.rigid:
            a = (t_m + t_c - road_torque(w * R_W) / RATIO) / (J_M + J_WHEEL / RATIO**2)
            return np.array([a, 0.0, a / RATIO])
        shaft = K_S * th + B_S * (x / RATIO - w)
        return np.array([(t_m + t_c - shaft / RATIO) / J_M, x / RATIO - w,
                         (shaft - road_torque(w * R_W)) / J_WHEEL])

    def advance(self, t_cmd: float, t_c: float, dt: float, sub: int = 4) -> float:
        """Integrate over dt; returns the vehicle acceleration at the end [m/s^2]."""
        h = dt / sub
        for _ in range(sub):
            if self.lag > 0.0:
                self.t_m += (t_cmd - self.t_m) * (1.0 - math.exp(-h / self.lag))
            else:
                self.t_m = t_cmd
            y = np.array([self.x, self.theta, self.w_w])
            k1 = self.accelerations(y, self.t_m, t_c)
            k2 = self.accelerations(y + h / 2 * k1, self.t_m, t_c)
            k3 = self.accelerations(y + h / 2 * k2, self.t_m, t_c)
            k4 = self.accelerations(y + h * k3, self.t_m, t_c)
            self.x, self.theta, self.w_w = (float(v) for v in
                                            y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
        state = np.array([self.x, self.theta, self.w_w])
        return float(self.accelerations(state, self.t_m, t_c)[2]) * R_W


def clutch_torque(t: float) -> float:
    """Drag on the driven plate: the kiss point in 25 ms, a ramp, and at 0.6 s the plates
    cross and the sign flips (the engine overtakes the motor)."""
    drag = (31.0 * (1.0 - math.exp(-t / 0.025)) + 103.0 * t)
    return -drag if t < 0.6 else drag


def balanced_driveline(**kw: object) -> Driveline:
    """Accelerating at the cycle's 0.46 m/s^2 with the shaft carrying that, clutch open."""
    a = 0.46
    w_w = 120.0 / RATIO
    shaft = J_WHEEL * a / R_W + road_torque(w_w * R_W)
    plant = Driveline(x=120.0, theta=shaft / K_S, w_w=w_w, **kw)  # type: ignore[arg-type]
    plant.t_m = J_M * a / R_W * RATIO + shaft / RATIO
    return plant


def run(controller: SlidingModeController | GpSlidingModeController, plant: Driveline,
        seconds: float = 1.0) -> dict[str, np.ndarray]:
    x_d_rate = 0.46 / R_W * RATIO
    if isinstance(controller, GpSlidingModeController):
        controller.reset(plant.x, 120.0, x_d_rate, plant.t_m)
    else:
        controller.reset(plant.x, 120.0, plant.t_m)
    log: dict[str, list[float]] = {"s": [], "jerk_a": [], "x": [], "theta_error": []}
    for k in range(round(seconds / DT)):
        t = k * DT
        t_c = clutch_torque(t)
        m = MotorInputs(x=plant.x, x_d=120.0 + x_d_rate * t, x_d_rate=x_d_rate, t=t, t_c=t_c,
                        w_w=plant.w_w, t_load=road_torque(plant.w_w * R_W))
        if isinstance(controller, GpSlidingModeController):
            u = controller.step(m, DT)
            log["theta_error"].append(controller.theta_s - plant.theta)
        else:
            u = controller.step(m, DT)
        log["jerk_a"].append(plant.advance(u, t_c, DT))
        log["s"].append(controller.s)
        log["x"].append(plant.x)
    return {key: np.array(val) for key, val in log.items()}


def test_smc_on_its_own_rigid_model_stays_on_the_surface() -> None:
    """Eq. 13 makes dS/dt = 0: on the rigid model the law assumes (no lag), starting off the
    cycle, S stays near 0 and x follows x* = x_d + e0 exp(-alpha t) (no reaching phase)."""
    plant = balanced_driveline(lag=0.0, rigid=True)
    plant.x = 121.5  # 1.5 rad/s above the cycle at the slip start
    out = run(SlidingModeController(smc_params()), plant)
    t = np.arange(len(out["x"])) * DT + DT
    x_star = 120.0 + 0.46 / R_W * RATIO * t + 1.5 * np.exp(-SURFACE.alpha * t)
    assert np.max(np.abs(out["s"])) < 0.02
    assert np.max(np.abs(out["x"] - x_star)) < 0.02


def test_gp_smc_observer_follows_the_shaft_twist() -> None:
    plant = balanced_driveline()
    out = run(GpSlidingModeController(gp_params()), plant)
    twist = K_S * np.abs(out["theta_error"])  # as a shaft torque error at the wheels [Nm]
    assert np.max(twist) < 5.0  # of ~4500 Nm carried


def test_gp_smc_without_a_step_is_eq_13_with_the_shaft_of_eq_16() -> None:
    gp = GpSlidingModeController(gp_params(step=0.0))
    gp.reset(121.0, 120.0, 10.0, 380.0)
    smc = SlidingModeController(smc_params())
    smc.reset(121.0, 120.0)
    m = inputs(121.2, 0.0)
    u_gp, u_smc = gp.step(m, DT), smc.step(m, DT)
    shaft = K_S * gp.theta_s + B_S * (m.x / RATIO - m.w_w)
    assert gp.terms["wheel side"] == pytest.approx(shaft / RATIO, rel=1e-12)
    same = ("J_m x_d'", "-(J_m/k) M0 alpha exp(-alpha t)", "b_m x", "-T_c", "-d",
            "-chi theta(s)")
    assert all(gp.terms[name] == smc.terms[name] for name in same)
    assert u_gp - u_smc == pytest.approx(gp.terms["wheel side"] - smc.terms["wheel side"])


def fine_rk4(f: Callable[[float, float], float], x: float, h: float, n: int = 7000) -> float:
    """The reference: classical RK4 at a step n times finer (not the scheme under test)."""
    dt = h / n
    for i in range(n):
        tau = i * dt
        k1 = f(tau, x)
        k2 = f(tau + dt / 2, x + dt / 2 * k1)
        k3 = f(tau + dt / 2, x + dt / 2 * k2)
        k4 = f(tau + dt, x + dt * k3)
        x += dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6
    return x


def eq_16_step(compensated: bool, t_c_rate: float = 0.0) -> tuple[GpSlidingModeController,
                                                                   MotorInputs, float, float]:
    """One GP-SMC step after a command of 450 Nm, the motor still at 380 Nm."""
    gp = GpSlidingModeController(gp_params(compensated=compensated))
    gp.reset(121.0, 120.0, 10.0, 380.0)
    gp.flight.t_cmd_prev = 450.0  # a new command on its way (through the 5 ms lag, if modelled)
    m = inputs(121.0, 0.05, w_w=10.97)
    gp.twist_rate_prev = m.x / RATIO - m.w_w  # no observer update inside this step
    rate = m.x / RATIO - m.w_w
    theta0 = gp.theta_s + rate * DT  # the observer's trapezoid over the last step
    gp.flight.t_c_prev, gp.flight.t_c_rate = m.t_c, t_c_rate  # the clutch torque's trend
    gp.step(m, DT)
    return gp, m, theta0, rate


def test_gp_smc_state_is_the_solution_of_eq_16_over_its_step() -> None:
    """By default the law is evaluated at x(t + h), h = 2 ms, of Eq. 16/18 as printed: u_1 the
    command in force (450 Nm, acting at once), T_c held. Against a fine classical RK4."""
    gp, m, theta0, rate = eq_16_step(compensated=False, t_c_rate=500.0)

    def f(tau: float, x: float) -> float:
        shaft = K_S * (theta0 + rate * tau) + B_S * (x / RATIO - m.w_w)
        return (450.0 + m.t_c - shaft / RATIO) / J_M

    x = fine_rk4(f, m.x, DT)
    assert abs(x - m.x) > 1e-3  # the step moves the speed ...
    assert gp.x_pred == pytest.approx(x, abs=1e-9)  # ... and the scheme follows it (O(h^5))
    assert gp.terms["-T_c"] == -m.t_c  # held: no trend without the compensation


def test_the_group_preserving_and_the_classical_scheme_agree_over_the_step() -> None:
    """Both are fourth order: over a 2 ms step of this smooth scalar equation they differ by
    less than a nanoradian per second, so the scheme cannot be what separates the cases."""
    gp = GpSlidingModeController(gp_params())
    classical = GpSlidingModeController(replace(gp_params(), scheme="classical_rk4"))
    m = inputs(121.0, 0.05, w_w=10.97)
    for law in (gp, classical):
        law.reset(121.0, 120.0, 10.0, 450.0)
        law.step(m, DT)
    assert gp.x_pred != m.x and abs(gp.x_pred - classical.x_pred) < 1e-9


def test_with_the_delay_compensation_the_solution_spans_the_torque_in_flight() -> None:
    """On (not the paper's): over 7 ms, the motor torque through its 5 ms lag, the clutch
    torque along its trend. One 7 ms group-preserving step against 7000 small ones: the lag
    inside the step costs it 4e-4 rad/s."""
    gp, m, theta0, rate = eq_16_step(compensated=True, t_c_rate=500.0)

    def f(tau: float, x: float) -> float:
        t_m = 450.0 + (380.0 - 450.0) * math.exp(-tau / 0.005)
        shaft = K_S * (theta0 + rate * tau) + B_S * (x / RATIO - m.w_w)
        return (t_m + m.t_c + gp.flight.t_c_rate * tau - shaft / RATIO) / J_M

    assert gp.flight.t_c_rate == pytest.approx(500.0 * 0.02 / 0.022)  # filtered: no new rate
    assert gp.x_pred == pytest.approx(fine_rk4(f, m.x, 0.007), abs=1e-3)
    assert gp.terms["-T_c"] == pytest.approx(-(m.t_c + gp.flight.t_c_rate * 0.007))


def test_compensated_smc_is_eq_13_at_its_rigid_models_solution() -> None:
    """Case II with the same compensation: the rigid model of Eq. 13 with the motor torque
    through its lag has a closed-form solution, x(h) = x + [(u + T_c - T_L / i) h + (T_m0 - u)
    lag (1 - exp(-h / lag))] / (J_m + J_w / i^2) (b_m = b_w = 0, T_c constant)."""
    smc = SlidingModeController(smc_params(compensated=True))
    smc.reset(121.0, 120.0, t_m_now=380.0)
    smc.flight.t_cmd_prev = 450.0
    m = inputs(121.0, 0.05, t_c=-60.0)
    smc.step(m, DT)  # first step: the trend starts at zero
    h, lag, j = 0.007, 0.005, J_M + J_WHEEL / RATIO**2
    x_h = m.x + ((450.0 - 60.0 - m.t_load / RATIO) * h
                 + (380.0 - 450.0) * lag * (1.0 - math.exp(-h / lag))) / j
    # RK4 on a right-hand side that does not depend on x is Simpson's rule: its error is
    # h^5 / 2880 |f| at most, f = (T_m0 - u) / (lag^4 j) exp(-tau / lag)
    simpson = h**5 / 2880.0 * 70.0 / (lag**4 * j)
    assert smc.terms["x_ahead"] == pytest.approx(x_h, abs=simpson)
    assert abs(smc.terms["x_ahead"] - x_h) > 0.1 * simpson  # (the bound is not loose)
    off = SlidingModeController(smc_params())
    off.reset(121.0, 120.0, t_m_now=380.0)
    off.step(m, DT)
    assert off.terms["x_ahead"] == m.x  # off: the law of the state now, as Eq. 13 is printed


def test_gp_smc_holds_the_surface_closer_than_smc_on_a_compliant_driveline() -> None:
    """Same surface, gains and plant (compliant shaft, 5 ms motor lag, 2 ms sampling, the
    clutch's kiss, ramp and sign flip), both without the delay compensation and both with it:
    GP-SMC's |S| (of the measured state) and the vehicle's jerk are smaller. Measured: off,
    |S| 0.65 against 0.71, jerk 0.64 against 0.69 m/s^3; on, |S| 0.37 against 0.50, jerk 0.53
    against 0.62: the compensation helps both laws, and GP-SMC more."""
    for compensated, s_ratio, jerk_ratio in ((False, 0.95, 0.95), (True, 0.8, 0.9)):
        smc = run(SlidingModeController(smc_params(compensated)), balanced_driveline())
        gp = run(GpSlidingModeController(gp_params(compensated=compensated)),
                 balanced_driveline())
        assert np.max(np.abs(gp["s"])) < s_ratio * np.max(np.abs(smc["s"])), compensated
        jerk_smc = np.max(np.abs(np.diff(smc["jerk_a"]) / DT))
        jerk_gp = np.max(np.abs(np.diff(gp["jerk_a"]) / DT))
        assert jerk_gp < jerk_ratio * jerk_smc, (compensated, jerk_gp, jerk_smc)


def test_both_laws_share_the_surface_from_the_calibration() -> None:
    from ecu_node.calibration import calibrate
    from ecu_node.params import nominal_from_config
    from hevhil.config import load_config

    config = load_config("config")
    cal = calibrate(nominal_from_config(config.vehicle, config.scenario), config.scenario,
                    config.controllers)
    assert cal.gp_smc.smc is cal.smc  # k, alpha, chi, sigma, the nominal model and the delay
    assert not cal.smc.compensation.enabled  # compensation: one object; off by default
    surface = config.controllers.surface
    assert replace(cal.smc.surface) == SurfaceParams(
        k=surface.k, alpha=surface.alpha_per_s, chi=surface.chi_nm, sigma=surface.sigma_rad_s)
    assert cal.gp_smc.k_s == config.vehicle.shaft.stiffness
    assert_allclose(cal.smc.j_w, J_WHEEL)
