"""The ECU node: the controller triggered by the plant's frames, answering with ECU_Command.

On every PLANT_Speeds that passes its checks the ECU steps the controller with the latest
PLANT_Torques and PLANT_Speeds values (the same merged view as `hevhil.harness.link.Link`) and sends
ECU_Command with the same Step. Its time is the plant's step count (t = k times the DBC's
control period, k unwrapped from the Step by ecu_node.safety.StepClock), so lockstep and
in-process runs see the same t. Safe state (ecu_node.safety.EcuGuard): without valid plant data,
without a synchronised step count (`--rejoin`, or a long loss) or with a peer whose DbcHash
differs from ours, it sends zero torque and an open clutch and flags PlantDataInvalid /
DbcMismatch in ECU_Status; when data returns it re-synchronises its mode with the plant's
reported clutch state. ECU_Status and ECU_Heartbeat follow the DBC's cycle times: on step
time in lockstep, on the wall clock in realtime. A plant that goes silent is waited for (in
the safe state) up to --peer-timeout.

Timing: the response time from a trigger frame's arrival to the command leaving is booked as
lateness; one longer than a control period is an overrun (the plant could not use it in time).
"""

from __future__ import annotations

import logging
import time
from typing import Any

import can

from ecu_node.ecu import Ecu
from ecu_node.protocol import EcuProtocol
from ecu_node.safety import EcuGuard, StepClock, StepPhase
from hevhil.errors import ConfigError
from hevhil.protocol.codec import Decoder
from hevhil.runtime.clock import LatenessStats
from hevhil.runtime.fault_plan import FaultHook
from hevhil.runtime.node_cli import PeerLost
from hevhil.runtime.nodes import Cyclic, DbcIdentity, Started, Transmitter, heartbeat, safe_command

log = logging.getLogger(__name__)

NODE = "ECU"
IDLE_POLL_S = 0.05
MISSING_END_STEPS = 50  # plant silent this close to the end: it finished, its last frames lost


class EcuNode:
    """One run of the ECU on a started bus: `run(n_control)`, then `summary`."""

    def __init__(self, started: Started, case: str, realtime: bool, peer_timeout_s: float,
                 silence_timeout_s: float = 2.0) -> None:
        self.io = started
        config, dbc = started.config, started.dbc
        self.loop = started.timing
        self.ecu = Ecu(config, EcuProtocol.from_dbc(dbc), case)
        self.case_code = dbc.case_code(case)
        self.guard = EcuGuard(self.ecu, safe_command(dbc), dbc.code("ClutchState", "LOCKED"))
        self.identity = DbcIdentity(dbc, "PLANT_Heartbeat")
        self.heartbeat_id = dbc.message("PLANT_Heartbeat").frame_id
        self.hook = FaultHook(started.faults, dbc, NODE) if started.faults else None
        self._speeds_ns = 0  # arrival of the last PLANT_Speeds handled
        self._kernel_ns = 0  # the kernel's receive time of the frame being handled
        self.stale_steps = 0
        rejoin = bool(getattr(started.args, "rejoin", False))
        if rejoin and not realtime:
            raise ConfigError("--rejoin: only with --clock realtime (a lockstep plant stops "
                              "when its ECU does)")
        self.phase = StepPhase(dbc.step_modulo, dbc.control_steps("PLANT_Heartbeat"),
                               dbc.control_period_ns)
        self.clock = StepClock(self.phase, synchronised=not rejoin, realtime=realtime)
        self.realtime = realtime
        self.tx = Transmitter(started, NODE)
        self.rx = Decoder(dbc, NODE, start_ns=time.monotonic_ns() if realtime else 0)
        self.ids = {dbc.message(n).frame_id: n for n in ("PLANT_Torques", "PLANT_Speeds")}
        self.status_due = Cyclic(dbc.cycle_ns("ECU_Status"))
        self.heartbeat_due = Cyclic(dbc.cycle_ns("ECU_Heartbeat"))
        self.announce_due = Cyclic(dbc.cycle_ns("ECU_Heartbeat"))  # lockstep, before step 0
        self.peer_timeout_s, self.silence_timeout_s = peer_timeout_s, silence_timeout_s
        self.seen: dict[str, float] = {}
        self.k = -1  # last control step answered, unwrapped
        self.timing = LatenessStats(self.loop.control_ns)
        self.t0_ns = time.monotonic_ns()
        self.now_ns = 0

    def run(self, n_control: int) -> None:
        """Answer the plant until its last step, or fail when it goes silent too early."""
        period = self.phase.period
        if not self.clock.synchronised and n_control > period:
            raise ConfigError(f"--rejoin: the heartbeat phase fixes the step only within "
                              f"{period * self.loop.control_ns / 1e9:g} s; this run has "
                              f"{n_control} steps")
        last_heard = time.monotonic()
        while self.k < n_control - 1:
            self._idle_frames()
            self._release_due()
            item = self.io.inbox.get(IDLE_POLL_S if not self.hook else 0.001)
            if item is not None:
                last_heard = time.monotonic()
                self._handle(*item)
                continue
            silent = time.monotonic() - last_heard
            if self.k < 0 and silent > self.peer_timeout_s:
                raise PeerLost(f"no plant frame within {self.peer_timeout_s:g} s on "
                               f"{self.io.bus_description}: is plant_node running?")
            if self.k >= 0 and silent > self.silence_timeout_s \
                    and self.k >= n_control - 1 - MISSING_END_STEPS:
                return  # the plant finished; its last few frames did not reach us
            if self.k >= 0 and silent > self.peer_timeout_s:
                raise PeerLost(f"plant silent for {silent:.1f} s after step {self.k} "
                               f"of {n_control}")

    def _handle(self, arrived_ns: int, msg: can.Message) -> None:
        if not self.hook:
            self._handle_frame(arrived_ns, msg)
            return
        for frame in self.hook.receive(msg, self._fault_time()):
            self._handle_frame(arrived_ns, frame)

    def _fault_time(self) -> float:
        """The plant's time as the ECU knows it: its last step plus the wall time since
        (so frames held back by a delay fall due even while no PLANT_Speeds gets through)."""
        since = (time.monotonic_ns() - self._speeds_ns) / 1e9 if self._speeds_ns else 0.0
        return max(self.k, 0) * self.loop.control_ns / 1e9 + since

    def _release_due(self) -> None:
        if self.hook:
            for frame in self.hook.due(self._fault_time()):
                self._handle_frame(time.monotonic_ns(), frame)

    def _handle_frame(self, arrived_ns: int, msg: can.Message) -> None:
        # The step clock judges gaps on the kernel's receive time where the bus gives one, so
        # an ECU that was merely starved (frames waiting in its socket) sees no gap.
        self._kernel_ns = int(msg.timestamp * 1e9) if msg.timestamp else arrived_ns
        now = time.monotonic_ns() if self.realtime else (self.k + 1) * self.loop.control_ns
        self.now_ns = now
        values = self.rx.decode(msg, now)
        if values is not None and msg.arbitration_id == self.heartbeat_id:
            self._on_heartbeat(values, arrived_ns)
        name = self.ids.get(msg.arbitration_id)
        if values is None or name is None:
            return
        self.seen.update(values)
        if name == "PLANT_Speeds":
            self._control(int(values["Step"]), now, arrived_ns)

    def _on_heartbeat(self, values: dict[str, float], arrived_ns: int) -> None:
        self.identity.check(values)
        if self.clock.on_heartbeat(self._kernel_ns):
            log.info("step count synchronised from the heartbeat phase: k=%s", self.clock.k)

    def _control(self, step: int, now_ns: int, arrived_ns: int) -> None:
        if self.clock.behind(step, self._kernel_ns):
            self.stale_steps += 1  # already answered: a late copy must not move the count
            return
        k = self.clock.on_speeds(step, self._kernel_ns)
        self._speeds_ns = time.monotonic_ns()  # handled now (arrival may be a backlog ago)
        self.k = self.k if k is None else k
        valid = all(self.rx.valid(n, now_ns) for n in self.ids.values())
        # t as the in-process harness computes it, to the last bit: mode timers compare to it.
        t = self.loop.step_time(max(self.k, 0))
        command = self.guard.step(self.seen, valid and k is not None, self.identity.mismatch, t)
        self.tx.send("ECU_Command", command, step=step)
        self.timing.record(arrived_ns, time.monotonic_ns())
        if not self.realtime:
            self._cyclic_frames(self.k * self.loop.control_ns)

    def _idle_frames(self) -> None:
        """Realtime: cyclic frames on the wall clock. Lockstep: heartbeats until the first step."""
        if self.realtime:
            self._cyclic_frames(time.monotonic_ns() - self.t0_ns)
        elif self.k < 0 and self.announce_due.due(time.monotonic_ns() - self.t0_ns):
            self._send_heartbeat()  # so a plant that starts later hears someone is there

    def _cyclic_frames(self, clock_ns: int) -> None:
        if self.status_due.due(clock_ns):
            # beyond the DBC's range the encoder saturates Overruns, and counts it
            status = {"Case": self.case_code, "SlidingVariable": 0.0, "EngineSpeedTarget": 0.0,
                      **self.guard.status(), "Overruns": self.timing.overruns}
            self.tx.send("ECU_Status", status)
        if self.heartbeat_due.due(clock_ns):
            self._send_heartbeat()

    def _send_heartbeat(self) -> None:
        self.tx.send("ECU_Heartbeat", heartbeat(self.io.dbc))

    def summary(self, clock: str, case: str) -> dict[str, Any]:
        timing = self.timing.summary()
        timing["response_p99_us"] = timing["lateness_p99_us"]
        return {"node": "ecu", "clock": clock, "case": case, "control_steps": self.k + 1,
                "timing": timing,
                "bus": {**self.tx.summary(),
                        "receive_errors": dict(self.io.inbox.errors),
                        **self.rx.summary(self.now_ns)},
                "safety": {**self.guard.summary(), "clock_resyncs": self.clock.resyncs,
                           "stale_steps": self.stale_steps, "lost_sync": self.clock.lost_sync,
                           "synchronised": self.clock.synchronised,
                           "dbc_identity": self.identity.summary()},
                "faults": dict(self.hook.counts) if self.hook else None}
