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

The step itself is compiled (:mod:`ecu_node.control_step`, one kernel on the ECU's state and
parameter records); this class builds the records from the configuration and the DBC's facts,
converts the node's dicts at the boundary, and gives the laws' state by name (``ecu.smc``,
``ecu.fuzzy``, ``ecu.modes``: the laws' own classes on the ECU's records).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, replace

from ecu_node import control_step as kernel
from ecu_node.anti_jerk import ActiveDamper
from ecu_node.calibration import Calibration, calibrate
from ecu_node.clutch_torque import ClutchTorqueEstimate
from ecu_node.control_step import COMMAND, ENGINE_LAWS, MOTOR_LAWS
from ecu_node.drive_cycle import DriveCycle
from ecu_node.driver import Driver
from ecu_node.ems import Ems
from ecu_node.fuzzy_pi import FuzzyPI
from ecu_node.gp_smc import GpSlidingModeController
from ecu_node.mode_manager import Mode, ModeManager
from ecu_node.params import RPM, nominal_from_config
from ecu_node.protocol import EcuProtocol
from ecu_node.smc import SlidingModeController
from hevhil.config import Config
from hevhil.errors import ConfigError

REQUIRED = ("EngineSpeed", "MotorSpeed", "VehicleSpeed", "ClutchState", "ClutchTorque")
__all__ = ["COMMAND", "ENGINE_LAWS", "MOTOR_LAWS", "TABLE_4", "CaseSpec", "Ecu"]
# The parameters a diagnostic tester may calibrate (hevhil.protocol.uds.catalog's calibration
# DIDs by name): the surface's, shared by SMC and GP-SMC, and the fuzzy PI's gain ranges.
SURFACE_PARAMETERS = {"smc.k": "k", "smc.chi": "chi", "smc.sigma": "sigma"}
FUZZY_PARAMETERS = {f"fuzzy_pi.{name}": name for name in ("kp_min", "kp_max", "ki_min", "ki_max")}


@dataclass(frozen=True)
class CaseSpec:
    """Which law drives each machine while the clutch slips."""

    motor: str  # one of MOTOR_LAWS
    engine: str  # one of ENGINE_LAWS


TABLE_4 = {"I": CaseSpec("ems", "ems"), "II": CaseSpec("smc", "ems"),
           "III": CaseSpec("gp_smc", "fuzzy_pi")}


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
        cal = calibrate(n, scenario, config.controllers)
        self.cycle = DriveCycle(scenario.drive_cycle)
        self.st = kernel.fresh_state()
        self._bind(cal)

    def __deepcopy__(self, memo: dict[int, object]) -> Ecu:
        """A copy on a copy of the state record, its laws' views bound to that copy (a deep
        copy of a view would be an array of its own, cut off from the state)."""
        twin = copy.copy(self)
        memo[id(self)] = twin
        twin.st = self.st.copy()
        twin._bind(self.cal)  # noqa: SLF001 - its own class
        return twin

    def _bind(self, cal: Calibration) -> None:
        """The parameter record of `cal`, and the laws' views on the state record."""
        self.cal, n, st = cal, self.nominal, self.st
        self.params = kernel.params_record(
            {"mode": cal.mode, "driver": cal.driver, "ems": cal.ems, "clutch": cal.clutch,
             "clutch_model": cal.clutch_model, "smc": cal.smc, "gp_smc": cal.gp_smc,
             "fuzzy": cal.fuzzy}, n.record, self._top(self.protocol))
        self.modes = ModeManager(cal.mode, st["modes"])
        self.driver = Driver(cal.driver, n, st["driver"])
        self.ems = Ems(cal.ems, st["ems"])
        self.smc = SlidingModeController(cal.smc, st["smc"])
        self.gp_smc = GpSlidingModeController(cal.gp_smc, st["gp_smc"])
        self.fuzzy = FuzzyPI(cal.fuzzy, st["fuzzy"])
        self.damper = ActiveDamper(cal.anti_jerk.gain_nm_s_per_rad, cal.anti_jerk.filter_s,
                                   st["damper"])
        self.clutch = ClutchTorqueEstimate(cal.clutch_model, st=st["clutch"])

    def _top(self, protocol: EcuProtocol) -> dict[str, float]:
        cal, spec = self.cal, self.spec
        idle, damper = cal.idle, cal.anti_jerk
        ranges = {side: protocol.ranges[signal] for side, signal in
                  (("engine", "EngineTorqueReq"), ("motor", "MotorTorqueReq"),
                   ("force", "ClutchForceReq"))}
        return {"idle_kp": idle.kp, "idle_ki": idle.ki, "idle_limit": idle.integral_limit_rad,
                "idle_max": idle.torque_max_nm, "damper_gain": damper.gain_nm_s_per_rad,
                "damper_filter": damper.filter_s,
                "source": kernel.SOURCES.index(cal.clutch_torque_source),
                "motor_law": MOTOR_LAWS.index(spec.motor),
                "engine_law": ENGINE_LAWS.index(spec.engine),
                "period": protocol.control_period_s,
                **{f"{side}_{end}": bound[i] for side, bound in ranges.items()
                   for i, end in enumerate(("lo", "hi"))}}

    # -- the step -------------------------------------------------------------------------
    def step(self, measurements: Mapping[str, float], t: float) -> dict[str, float]:
        try:
            w_e, w_m, v, state, t_c = (float(measurements[k]) for k in REQUIRED)
            meas = (1.0, w_e, w_m, v, state, t_c)
        except (KeyError, TypeError, ValueError):
            meas = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        out = kernel.control_step(self.st, self.params, self.cycle.table, meas, float(t))
        return dict(zip(COMMAND, out, strict=True))

    def warm_up(self) -> None:
        """Load (or compile) the control step's machine code now, on a copy of the state: a
        node calls it before its loop, so the first answer does not pay for it."""
        kernel.control_step(self.st.copy(), self.params, self.cycle.table, (0.0,) * 6, 0.0)

    @property
    def mode(self) -> Mode:
        return Mode(int(self.st[0]["mode"]))

    @property
    def t_c(self) -> float:
        """Nm, the clutch torque the motor laws took at the last step (Eq. 3; DBC sign)."""
        return float(self.st[0]["t_c"])

    def status(self) -> dict[str, float]:
        """ECU_Status signals (DBC units): the active motor law's sliding variable while the
        clutch slips or the lock blends, the engine speed target."""
        s = self.st[0]
        coordinated = self.spec.motor != "ems" and self.mode in (Mode.CLUTCH_SLIP,
                                                                 Mode.CLUTCH_LOCK)
        clamp = self.protocol.clamp
        return {
            "Case": float(self.protocol.case_codes[self.case]),
            "PlantDataInvalid": float(not s["valid"]),
            "SlidingVariable": clamp("SlidingVariable", float(s["s"]) if coordinated else 0.0),
            "EngineSpeedTarget": clamp("EngineSpeedTarget", float(s["w_e_target"]) / RPM),
        }

    def resync(self, mode: Mode, t: float) -> None:
        """Continue in ``mode`` from ``t`` (EV or HYBRID after a loss of plant data).

        In HYBRID the clutch request starts at the full clamp, so a locked clutch is not
        released while the lock ramp would climb back from zero.
        """
        if mode not in (Mode.EV, Mode.HYBRID):
            raise ValueError(f"resync: expected EV or HYBRID, got {Mode(mode).name}")
        self.modes.force(mode, t)
        s = self.st[0]
        s["mode"] = int(mode)
        for name in ("engine", "motor", "starter", "ignition"):
            s[name] = 0.0
        s["force"] = self.cal.clutch.max_force if mode == Mode.HYBRID else 0.0
        self.clutch.force = float(s["force"])

    # -- what a diagnostic tester reads and calibrates --------------------------------------
    @property
    def sliding_surface(self) -> float:
        """rad/s, the motor law's sliding variable s at its last step (0 before a slip)."""
        return float(self.st[0]["s"])

    @property
    def fuzzy_gains(self) -> tuple[float, float]:
        """The fuzzy PI's current (Kp, Ki): its last step's, Kp_min and Ki_min before one."""
        terms = self.fuzzy.terms
        if not terms:
            return self.cal.fuzzy.kp_min, self.cal.fuzzy.ki_min
        return terms["kp"], terms["ki"]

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
        self._bind(replace(self.cal, smc=smc, gp_smc=gp_smc, fuzzy=fuzzy))
