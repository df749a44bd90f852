"""The ECU: mode manager, driver, EMS and the paper's three cases (its Table 4), wired.

``Ecu.step(measurements, t) -> ECU_Command signals`` takes the plant's signals by DBC name in
DBC units; inside, everything is SI. The cases differ only while the clutch slips and during
the lock blend, as the paper's Table 4 and Section 4 define them:

=====  ==========================================  =======================================
case   motor                                       engine
=====  ==========================================  =======================================
I      the EMS's command ("without coordinated    the EMS's command
       control": demand minus the engine's share)
II     SMC (Eq. 12-14)                             the EMS's command ("the engine still
                                                   followed control commands that came
                                                   from the vehicle energy management
                                                   strategy")
III    GP-SMC (Eq. 16-19)                          fuzzy-adaptive PI on the engine speed,
                                                   target the driven plate's (Eq. 20-24)
=====  ==========================================  =======================================

The clutch force follows one fixed schedule in every case (Table 4 names no clutch control).
Outside the slip all cases run the same code: EV on the motor, the engine started to idle by
the starter and its idle governor, and after the lock the EMS's split. An optional active
driveline damper (``anti_jerk``, not in the paper) is off by default, and so is the delay
compensation of the motor laws (:mod:`ecu_node.delay_compensation`, not in the paper, the same
for cases II and III). The motor laws' clutch torque is Eq. 3 on the ECU's own clamp-force
command (:mod:`ecu_node.clutch_torque`), not a measurement.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

from ecu_node.anti_jerk import ActiveDamper
from ecu_node.calibration import calibrate, idle_governor
from ecu_node.clutch_torque import ClutchTorqueEstimate
from ecu_node.drive_cycle import DriveCycle
from ecu_node.driver import Driver
from ecu_node.ems import Ems
from ecu_node.engagement import ramp_force, toward_full_clamp
from ecu_node.fuzzy_pi import FuzzyPI
from ecu_node.gp_smc import GpSlidingModeController
from ecu_node.mode_manager import Mode, ModeInputs, ModeManager
from ecu_node.params import KMH, RPM, nominal_from_config
from ecu_node.protocol import EcuProtocol
from ecu_node.smc import MotorInputs, SlidingModeController, torque_limit
from hevhil.config import Config
from hevhil.errors import ConfigError
from hevhil.protocol.tables import ClutchState

REQUIRED = ("EngineSpeed", "MotorSpeed", "VehicleSpeed", "ClutchState", "ClutchTorque")
# The parameters a diagnostic tester may calibrate (hevhil.protocol.uds.catalog's calibration
# DIDs by name): the surface's, shared by SMC and GP-SMC, and the fuzzy PI's gain ranges.
SURFACE_PARAMETERS = {"smc.k": "k", "smc.chi": "chi", "smc.sigma": "sigma"}
FUZZY_PARAMETERS = {f"fuzzy_pi.{name}": name for name in ("kp_min", "kp_max", "ki_min", "ki_max")}
MOTOR_LAWS = ("ems", "smc", "gp_smc")
ENGINE_LAWS = ("ems", "fuzzy_pi")


@dataclass(frozen=True)
class CaseSpec:
    """Which law drives each machine while the clutch slips."""

    motor: str  # one of MOTOR_LAWS
    engine: str  # one of ENGINE_LAWS


TABLE_4 = {"I": CaseSpec("ems", "ems"), "II": CaseSpec("smc", "ems"),
           "III": CaseSpec("gp_smc", "fuzzy_pi")}


@dataclass(slots=True)
class Meas:
    """One step's measurements in SI."""

    w_e: float  # rad/s
    w_m: float  # rad/s
    v: float  # m/s
    clutch_state: int
    t_c: float  # Nm, positive from engine to driven plate


@dataclass(slots=True)
class Cmd:
    """One step's actuator requests in SI (engine: indicated, friction included)."""

    engine: float = 0.0
    motor: float = 0.0
    force: float = 0.0
    starter: bool = False
    ignition: bool = False


class Ecu:
    """``step(measurements, t) -> ECU_Command signals``; ``status()`` for ECU_Status.

    ``config`` is the ECU's own vehicle data, scenario and gains; ``protocol`` what it takes from
    the DBC. ``spec`` replaces Table 4's laws for ``case`` (the ablations that measure what
    separates case III from case II); the case label still goes on the bus.
    """

    def __init__(self, config: Config, protocol: EcuProtocol, case: str,
                 spec: CaseSpec | None = None) -> None:
        if case not in protocol.cases:
            raise ConfigError(f"case: expected one of {', '.join(protocol.cases)}, got {case!r}")
        if spec is None and case not in TABLE_4:
            raise ConfigError(f"case {case!r}: the DBC's Case table has it, but Table 4 gives "
                              f"laws only for {', '.join(TABLE_4)}")
        self.case, self.protocol = case, protocol
        self.spec = TABLE_4[case] if spec is None else spec
        if self.spec.motor not in MOTOR_LAWS or self.spec.engine not in ENGINE_LAWS:
            raise ValueError(f"spec: unknown law in {self.spec}")
        scenario = config.scenario
        self.nominal = n = nominal_from_config(config.vehicle, scenario)
        self.cal = cal = calibrate(n, scenario, config.controllers)
        self.cycle = DriveCycle(scenario.drive_cycle)
        self.modes = ModeManager(cal.mode)
        self.driver = Driver(cal.driver, n)
        self.ems = Ems(cal.ems)
        self.idle = idle_governor(cal)
        self.smc = SlidingModeController(cal.smc)
        self.gp_smc = GpSlidingModeController(cal.gp_smc)
        self.fuzzy = FuzzyPI(cal.fuzzy)
        self.damper = ActiveDamper(cal.anti_jerk.gain_nm_s_per_rad, cal.anti_jerk.filter_s)
        self.clutch = ClutchTorqueEstimate(cal.clutch_model)
        self.t_c = 0.0  # Nm, the clutch torque the motor laws take (Eq. 3; DBC sign)
        self.mode = Mode.EV
        self._t_prev: float | None = None
        self._cmd = Cmd()
        self._slip_t0 = 0.0  # s, when the slip began (t = 0 of Eq. 12)
        self._engine_net = 0.0  # Nm, last net engine torque asked for
        self._engine_model = 0.0  # Nm, the net engine torque believed to act (through its lag)
        self._w_e_target = 0.0
        self._s = 0.0
        self._valid = True

    # -- the step -------------------------------------------------------------------------
    def step(self, measurements: Mapping[str, float], t: float) -> dict[str, float]:
        prev, self._t_prev = self._t_prev, t
        dt = self.protocol.control_period_s if prev is None or t <= prev else t - prev
        self.clutch.advance(self._cmd.force, dt)  # the force asked for over the last step
        m = self._read(measurements)
        self._valid = m is not None
        inputs = (ModeInputs(0.0, 0.0, 0, plant_valid=False) if m is None else
                  ModeInputs(m.v / KMH, m.w_e / RPM, m.clutch_state))
        mode = self.modes.step(inputs, t)
        if m is None:
            self._cmd, self.mode, self._w_e_target = Cmd(), mode, 0.0
            return self._to_dbc(self._cmd, mode)
        if mode != self.mode:
            self._enter(mode, m, t)
        self.mode = mode
        v_ref, a_ref = self.cycle.target(t)
        demand = self.driver.step(m.v, v_ref, a_ref, dt) / self.nominal.ratio  # at the motor
        self._track_engine(dt)
        self.t_c = self._clutch_torque(m)
        cmd = self._command(mode, m, t, dt, demand, v_ref, a_ref)
        n = self.nominal
        motor = cmd.motor
        if self.damper.gain > 0.0:  # the optional active damper (not the paper's)
            motor += self.damper.step(m.w_m, m.v / n.r_w * n.ratio, dt)
        limit = torque_limit(n.motor_t_max, n.motor_p_max, m.w_m)
        cmd.motor = min(max(motor, -limit), limit)
        self._cmd = cmd
        return self._to_dbc(self._cmd, mode)

    def status(self) -> dict[str, float]:
        """ECU_Status signals (DBC units)."""
        coordinated = self.spec.motor != "ems" and self.mode in (Mode.CLUTCH_SLIP,
                                                                 Mode.CLUTCH_LOCK)
        clamp = self.protocol.clamp
        return {
            "Case": float(self.protocol.case_codes[self.case]),
            "PlantDataInvalid": float(not self._valid),
            "SlidingVariable": clamp("SlidingVariable", self._s if coordinated else 0.0),
            "EngineSpeedTarget": clamp("EngineSpeedTarget", self._w_e_target / RPM),
        }

    def resync(self, mode: Mode, t: float) -> None:
        """Continue in ``mode`` from ``t`` (EV or HYBRID after a loss of plant data).

        In HYBRID the clutch request starts at the full clamp, so a locked clutch is not
        released while the lock ramp would climb back from zero.
        """
        if mode not in (Mode.EV, Mode.HYBRID):
            raise ValueError(f"resync: expected EV or HYBRID, got {Mode(mode).name}")
        self.modes.force(mode, t)
        self.mode = Mode(mode)
        self._cmd = Cmd(force=self.cal.clutch.max_force if mode == Mode.HYBRID else 0.0)
        self.clutch.force = self._cmd.force

    # -- what a diagnostic tester reads and calibrates --------------------------------------
    @property
    def sliding_surface(self) -> float:
        """rad/s, the motor law's sliding variable s at its last step (0 before a slip)."""
        return self._s

    @property
    def fuzzy_gains(self) -> tuple[float, float]:
        """The fuzzy PI's current (Kp, Ki)."""
        return self.fuzzy.pi.kp, self.fuzzy.pi.ki

    def calibration(self) -> dict[str, float]:
        """The calibratable parameters in effect, by their DID names."""
        surface, fuzzy = self.cal.smc.surface, self.cal.fuzzy
        return {**{name: getattr(surface, field) for name, field in SURFACE_PARAMETERS.items()},
                **{name: getattr(fuzzy, field) for name, field in FUZZY_PARAMETERS.items()}}

    def calibrate(self, changes: Mapping[str, float]) -> None:
        """Put calibration writes into the controllers, between two steps (the node calls it
        at a step boundary; the diagnostic server refuses writes while the clutch slips)."""
        unknown = set(changes) - set(SURFACE_PARAMETERS) - set(FUZZY_PARAMETERS)
        if unknown:
            raise KeyError(f"calibrate: no parameter {', '.join(sorted(unknown))}")
        surface = replace(self.cal.smc.surface, **{
            SURFACE_PARAMETERS[n]: v for n, v in changes.items() if n in SURFACE_PARAMETERS})
        fuzzy = replace(self.cal.fuzzy, **{
            FUZZY_PARAMETERS[n]: v for n, v in changes.items() if n in FUZZY_PARAMETERS})
        smc = replace(self.cal.smc, surface=surface)
        gp_smc = replace(self.cal.gp_smc, smc=smc)
        self.cal = replace(self.cal, smc=smc, gp_smc=gp_smc, fuzzy=fuzzy)
        self.smc.params, self.smc.surface.params = smc, surface
        self.gp_smc.params, self.gp_smc.surface.params = gp_smc, surface
        self.fuzzy.params = fuzzy

    # -- per mode -------------------------------------------------------------------------
    def _command(self, mode: Mode, m: Meas, t: float, dt: float, demand: float,
                 v_ref: float, a_ref: float) -> Cmd:
        if mode == Mode.SAFE:  # torques to zero, clutch open
            return Cmd()
        if mode == Mode.EV:
            self._w_e_target = 0.0
            return Cmd(motor=self.ems.ev(demand, m.w_m).motor)
        if mode in (Mode.ENGINE_START, Mode.SPEED_SYNC):
            # The starter drags the engine to idle and it fires; the clutch stays open until
            # the engine runs at idle (the paper: "The starting motor will start the engine
            # at idle speed, and then the clutch is locked").
            return Cmd(engine=self._idle_torque(m, dt), motor=self.ems.ev(demand, m.w_m).motor,
                       starter=mode == Mode.ENGINE_START, ignition=True)
        if mode == Mode.CLUTCH_SLIP:
            return self._slip(m, t, dt, demand, v_ref, a_ref)
        if mode == Mode.CLUTCH_LOCK:
            return self._lock_blend(m, t, dt, demand, v_ref, a_ref)
        return self._hybrid(m, dt, demand)

    def _idle_torque(self, m: Meas, dt: float) -> float:
        self._w_e_target = self.cal.mode.idle_rpm * RPM
        return self._engine_request(self.idle.step(self._w_e_target - m.w_e, dt), m)

    def _engine_request(self, net: float, m: Meas) -> float:
        """Net (brake) torque to the plant's indicated request: add the nominal friction."""
        self._engine_net = net
        return net + self.nominal.engine_friction(m.w_e)

    def _track_engine(self, dt: float) -> None:
        """The engine torque believed to act: the request through the nominal lag."""
        decay = math.exp(-dt / max(self.nominal.engine_lag, 1e-9))
        self._engine_model = self._engine_net + (self._engine_model - self._engine_net) * decay

    def _slip(self, m: Meas, t: float, dt: float, demand: float, v_ref: float,
              a_ref: float) -> Cmd:
        force = ramp_force(self.cal.clutch, self.modes.time_in_mode(t))
        split = self.ems.hybrid(demand, m.w_m, dt, self._engine_model)
        if self.spec.engine == "fuzzy_pi":
            self._w_e_target = m.w_m  # "synchronize with the driven plate speed"
            engine = self._engine_request(self.fuzzy.step(self._w_e_target, m.w_e, dt), m)
        else:
            self._w_e_target = 0.0
            engine = self._engine_request(split.engine, m)
        if self.spec.motor == "ems":
            motor = split.motor
        else:
            motor = self._motor_law(m, t, v_ref, a_ref, dt)
        return Cmd(engine=engine, motor=motor, force=force, ignition=True)

    def _lock_blend(self, m: Meas, t: float, dt: float, demand: float, v_ref: float,
                    a_ref: float) -> Cmd:
        """Locked: the EMS takes the engine (rate-limited from where it is) and the motor law
        hands over to the EMS's split over ``lock_blend_s``."""
        blend = min(self.modes.time_in_mode(t) / max(self.cal.mode.lock_blend, 1e-9), 1.0)
        target = self._hybrid(m, dt, demand)
        if self.spec.motor == "ems":
            return target
        law = self._motor_law(m, t, v_ref, a_ref, dt)
        target.motor = (1.0 - blend) * law + blend * target.motor
        return target

    def _hybrid(self, m: Meas, dt: float, demand: float) -> Cmd:
        self._w_e_target = 0.0
        split = self.ems.hybrid(demand, m.w_m, dt, self._engine_model)
        force = toward_full_clamp(self.cal.clutch, self._cmd.force, dt)
        return Cmd(engine=self._engine_request(split.engine, m), motor=split.motor,
                   force=force, ignition=True)

    # -- the motor laws -------------------------------------------------------------------
    def _clutch_torque(self, m: Meas) -> float:
        """Eq. 3's T_c as the ECU knows it (:mod:`ecu_node.clutch_torque`).

        Locked, the clutch passes the driving plate's input torque (Eq. 3, T_i): the engine's
        net torque, as the ECU's model of it (the request through the engine's lag), whichever
        the source; a measured clutch torque then moves with the motor torque at once
        (cancelling it would close a fast loop through the clutch). Slipping, Eq. 3 on the
        ECU's own clamp-force command (``estimate``, the default) or the bus's ClutchTorque
        (``measured``).
        """
        if self.cal.clutch_torque_source == "measured" and m.clutch_state != ClutchState.LOCKED:
            return m.t_c
        return self.clutch.torque(m.clutch_state, m.w_e, m.w_m, self._engine_model)

    def _motor_law(self, m: Meas, t: float, v_ref: float, a_ref: float, dt: float) -> float:
        """Case II/III motor torque on the surface of Eq. 12 (t from the slip's start)."""
        n = self.nominal
        locked = m.clutch_state == ClutchState.LOCKED
        inputs = MotorInputs(x=m.w_m, x_d=v_ref / n.r_w * n.ratio,
                             x_d_rate=a_ref / n.r_w * n.ratio, t=t - self._slip_t0,
                             t_c=self.t_c, w_w=m.v / n.r_w,
                             t_load=n.road_torque(m.v), locked=locked)
        if self.spec.motor == "gp_smc":
            u = self.gp_smc.step(inputs, dt)
            self._s = self.gp_smc.s
        else:
            u = self.smc.step(inputs, dt)
            self._s = self.smc.s
        return u

    # -- transitions and the DBC boundary -------------------------------------------------
    def _enter(self, mode: Mode, m: Meas, t: float) -> None:
        n = self.nominal
        if mode == Mode.ENGINE_START:
            self.idle.reset()
        if mode == Mode.CLUTCH_SLIP:
            self._slip_t0 = t
            v_ref, a_ref = self.cycle.target(t)
            x_d, x_d_rate = v_ref / n.r_w * n.ratio, a_ref / n.r_w * n.ratio
            self.smc.reset(m.w_m, x_d, self._cmd.motor)
            self.gp_smc.reset(m.w_m, x_d, x_d_rate, self._cmd.motor)
            self.fuzzy.reset()
            self.ems.start_hybrid(self._engine_net)  # from the idle governor's torque
        if mode == Mode.CLUTCH_LOCK and self.spec.engine == "fuzzy_pi":
            self.ems.start_hybrid(self._engine_net)  # from the fuzzy PI's last torque

    @staticmethod
    def _read(meas: Mapping[str, float]) -> Meas | None:
        try:
            values = [float(meas[k]) for k in REQUIRED]
        except (KeyError, TypeError, ValueError):
            return None
        if not all(math.isfinite(v) for v in values):
            return None
        w_e, w_m, v_kmh, state, t_c = values
        return Meas(w_e=w_e * RPM, w_m=w_m * RPM, v=v_kmh * KMH, clutch_state=int(state),
                    t_c=t_c)

    def _to_dbc(self, cmd: Cmd, mode: Mode) -> dict[str, float]:
        raw = {"EngineTorqueReq": cmd.engine if cmd.ignition else 0.0,
               "MotorTorqueReq": cmd.motor, "ClutchForceReq": cmd.force}
        out = {k: self.protocol.clamp(k, v) for k, v in raw.items()}
        out["StarterReq"] = float(cmd.starter)
        out["IgnitionReq"] = float(cmd.ignition)
        out["DriveMode"] = float(int(mode))
        return out
