"""Energy management: split the driver's torque demand between engine and motor.

The paper does not give its EMS; its cases I and II drive the engine (and in case I the motor
too) by its commands while the clutch slips ("the control commands for the engine and motor
came directly from the energy management strategy"), and after the lock "with the gradual
increase in engine torque, the motor torque decreased to 100 Nm". So the split here is the
hybrid one from the start of the engagement, and the engine's share rises at a limited rate
(``engine_rate``); the motor takes the rest of the demand beyond the engine torque the ECU
believes is acting (its request through the engine's lag), so the engine's slow response is not
a hole in the torque. The EMS knows nothing of the clutch: that is what "without coordinated
control" leaves it.
"""

from __future__ import annotations

from dataclasses import dataclass

from ecu_node.smc import torque_limit


@dataclass(frozen=True)
class EmsParams:
    engine_share: float  # -, share of a positive demand the engine takes in hybrid mode
    engine_torque_limit: float  # Nm, engine's upper torque for the split (its efficient band)
    engine_rate: float  # Nm/s, fastest rise of the engine's torque command
    engine_t_max: float  # Nm
    engine_p_max: float  # W
    motor_t_max: float  # Nm
    motor_p_max: float  # W


@dataclass(slots=True)
class Split:
    engine: float  # Nm net at the crank (friction not included)
    motor: float  # Nm at the motor shaft


class Ems:
    """Torque split, all torques at the motor shaft (= crank when the clutch is locked).

    ``ev`` is pure; ``hybrid`` carries the engine command from one step to the next for its
    rate limit (``start_hybrid`` sets where it starts from).
    """

    def __init__(self, params: EmsParams) -> None:
        self.params = params
        self.engine = 0.0  # Nm, last engine command of the hybrid split

    def ev(self, demand: float, w_m: float) -> Split:
        """EV: the motor takes the whole demand, within its limits."""
        p = self.params
        lim = torque_limit(p.motor_t_max, p.motor_p_max, w_m)
        return Split(engine=0.0, motor=min(max(demand, -lim), lim))

    def start_hybrid(self, engine_now: float) -> None:
        """The split takes over the engine from the torque it has now (bumpless)."""
        self.engine = engine_now

    def hybrid(self, demand: float, w: float, dt: float, engine_acting: float) -> Split:
        """HYBRID: engine its share up to its limit (rising at most ``engine_rate``), motor the
        rest of the demand beyond ``engine_acting``, the engine torque believed to act now
        (the command through the engine's lag); if the motor saturates, the engine tops up."""
        p = self.params
        e_full = torque_limit(p.engine_t_max, p.engine_p_max, w)
        e_lim = min(p.engine_torque_limit, e_full)
        m_lim = torque_limit(p.motor_t_max, p.motor_p_max, w)
        target = min(max(p.engine_share * demand, 0.0), e_lim)
        shortfall = demand - target - m_lim  # the motor cannot carry the rest
        target = min(target + max(shortfall, 0.0), e_full)
        self.engine = min(target, self.engine + p.engine_rate * dt)  # falls freely
        motor = min(max(demand - engine_acting, -m_lim), m_lim)
        return Split(engine=self.engine, motor=motor)
