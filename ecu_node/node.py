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

import copy
import logging
import time
from collections.abc import Callable
from typing import Any

import can

from ecu_node.diag.fault_memory import FaultContext
from ecu_node.diag.live import LiveValues
from ecu_node.diag.wiring import LoopDiagnostics
from ecu_node.ecu import Ecu
from ecu_node.mode_manager import Mode
from ecu_node.protocol import EcuProtocol
from ecu_node.safety import EcuGuard, StepClock, StepPhase, resync_mode
from hevhil.canio.own_frames import another_bench
from hevhil.console import plural
from hevhil.errors import ConfigError
from hevhil.protocol.codec import Decoder
from hevhil.protocol.receiver import TIMEOUT_CYCLES
from hevhil.runtime.clock import LatenessStats, WallClock
from hevhil.runtime.drive_cycle import DriveCycle
from hevhil.runtime.events import Kind
from hevhil.runtime.fault_plan import FaultHook
from hevhil.runtime.laps import Laps
from hevhil.runtime.node_cli import COLD_START_HINT, PeerLost
from hevhil.runtime.nodes import (
    Cyclic,
    DbcIdentity,
    Started,
    Transmitter,
    heartbeat,
    safe_command,
)
from hevhil.runtime.stop import request
from hevhil.runtime.warm_up import codec_first_calls, prepare
from hevhil.runtime.watch import OverrunWatch, ReceiveWatch, timed_out

log = logging.getLogger(__name__)

NODE = "ECU"
IDLE_POLL_S = 0.05
MISSING_END_STEPS = 50  # plant silent this close to the end: it finished, its last frames lost
DATA = ("PLANT_Torques", "PLANT_Speeds")  # what the control step needs, gated by EcuGuard
SPEEDS = "PLANT_Speeds"
SAFE_ACTION = "safe state: zero torque, clutch open, PlantDataInvalid set"
SILENT_ACTION = ("nothing to answer: the plant's own timeout takes it to its safe state; the "
                 "ECU answers in its safe state until the plant's data is valid again")
LATE_ANSWERS = "the commands went out a control period or more after their trigger"
LISTEN_CYCLES = 10  # PLANT_Speeds cycles heard out before the first heartbeat
NO_DEADLINE_NS = 2**62  # a lockstep answer's "period": none is ever late by it


class EcuNode:
    """One run of the ECU on a started bus: `run(n_control)`, then `summary`."""

    def __init__(self, started: Started, case: str, realtime: bool, peer_timeout_s: float,
                 silence_timeout_s: float = 2.0,
                 clock: Callable[[], int] = time.monotonic_ns) -> None:
        self.io = started
        self._clock = clock  # the receiver's clock in realtime (injected by tests)
        config, dbc = started.config, started.dbc
        self.loop = started.timing
        self._ecu_build = (config, EcuProtocol.from_dbc(dbc), case)  # an ECUReset builds anew
        self.ecu = Ecu(*self._ecu_build)
        self.ecu.warm_up()  # the compiled step loaded before the first frame, not in it
        self.case_code = dbc.case_code(case)
        self.slipping = dbc.code("ClutchState", "SLIPPING")
        self.diag: LoopDiagnostics | None = None  # `diagnose()`: the UDS server in the loop
        self.ecu_resets = 0
        self._p99_us = 0.0  # the lateness p99 as the fault monitors last took it
        self.guard = EcuGuard(self.ecu, safe_command(dbc), dbc.code("ClutchState", "LOCKED"))
        self.events = started.events
        self.events.sim_time = self._event_time
        self.identity = DbcIdentity(dbc, "PLANT_Heartbeat", self.events)
        self.heartbeat_id = dbc.message("PLANT_Heartbeat").frame_id
        cycle = DriveCycle(config.scenario.drive_cycle)
        self.hook = FaultHook(started.faults, dbc, NODE, cycle.lap_time) \
            if started.faults else None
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
        self.rejoin = rejoin
        self.realtime = realtime
        self.tx = Transmitter(started, NODE)
        self.rx = Decoder(dbc, NODE, start_ns=self._clock() if realtime else 0)
        self.watch = ReceiveWatch(self.rx.states, self.events, peer="PLANT",
                                  heartbeat="PLANT_Heartbeat", gated=DATA,
                                  actions={"PLANT_Status": "status only: the control step does "
                                                           "not use it"},
                                  ignored=self.rx.ignored,
                                  peer_lost_action=f"waiting for it up to {peer_timeout_s:g} s")
        self.overruns = OverrunWatch(self.events, LATE_ANSWERS)
        self.ids = {dbc.message(n).frame_id: n for n in DATA}
        self.status_due = Cyclic(dbc.cycle_ns("ECU_Status"))
        self.heartbeat_due = Cyclic(dbc.cycle_ns("ECU_Heartbeat"))
        self.announce_due = Cyclic(dbc.cycle_ns("ECU_Heartbeat"))  # lockstep, before step 0
        self.peer_timeout_s, self.silence_timeout_s = peer_timeout_s, silence_timeout_s
        self.seen: dict[str, float] = {}
        self.k = -1  # last control step answered, unwrapped
        # lockstep has no deadline: the response times are kept, no answer is an overrun
        self.timing = LatenessStats(self.loop.control_ns if realtime else NO_DEADLINE_NS)
        self.t0_ns = self._clock()
        self.now_ns = 0
        self.stop = request()
        self.wall = WallClock(lambda: self.laps.finish())
        self.sent_before_peer: dict[str, int] | None = None  # sent before the plant was heard
        self.sent_before_last: dict[str, int] | None = None  # ... before its last step came
        self._silence_told = False
        self._safe_since = 0.0
        self.warm_up: str | None = None  # what the real-time warm-up did (None: lockstep)
        lap_steps = round(cycle.lap_s / (self.loop.control_ns / 1e9))
        self.laps = Laps("ecu", cycle.lap_s, lap_steps, 1, log)
        self._lap_marks = (0, 0)  # safe-state entries and events when the lap began
        if rejoin:
            self.events.emit(Kind.RESTART, "ECU", "rejoining a run under way (--rejoin)",
                             "safe state until two PLANT_Heartbeats give the step count")

    def diagnose(self, diag: LoopDiagnostics) -> None:
        """Serve UDS from this loop: calibration at step boundaries, live values and one
        request after each command, fault monitors at ECU_Status's cycle, ECUReset."""
        self.diag = diag

    def run(self, n_control: int) -> None:
        """Answer the plant until its last step, or fail when it goes silent too early."""
        period = self.phase.period
        if not self.clock.synchronised and n_control > period:
            raise ConfigError(f"--rejoin: the heartbeat phase fixes the step only within "
                              f"{period * self.loop.control_ns / 1e9:g} s; this run has "
                              f"{plural(n_control, 'step')}")
        self.laps.laps = max(1, -(-n_control // self.laps.steps_per_lap))
        if self.realtime:  # before the first heartbeat, which starts the plant's clock
            self.warm_up = prepare(self._first_calls)
            log.info("%s", self.warm_up)
        with self.wall:
            self._answer(n_control)

    def _first_calls(self) -> None:
        """The warm-up's calls: the codec's, then a control step on a copy of the ECU and its
        guard fed the decoded zeros (the run's own ECU and codecs are untouched)."""
        seen = codec_first_calls(self.io.dbc, NODE)
        copy.deepcopy(self.guard).step(seen, True, False, 0.0)

    def _listen_before_announcing(self) -> None:
        """A plant's frames before this ECU's first heartbeat are a run already under way (a
        new plant waits silently for that heartbeat): another bench, unless --rejoin."""
        plant_ids = {m.frame_id: m.name for m in self.io.dbc.sent_by("PLANT")}
        deadline = time.monotonic() + LISTEN_CYCLES * self.io.dbc.cycle_ns(SPEEDS) / 1e9
        while (remaining := deadline - time.monotonic()) > 0:
            item = self.io.inbox.get(remaining)
            if item is None:
                continue
            if item[1].arbitration_id in plant_ids:
                raise another_bench(
                    f"a {plant_ids[item[1].arbitration_id]} before this ECU "
                    "announced itself, from a plant already running", self.io.bus_where,
                    "; or, to take over that run's plant, start the ECU with --rejoin")
            self.handle(*item)

    def _answer(self, n_control: int) -> None:
        if not self.rejoin:
            self._listen_before_announcing()
        last_heard = time.monotonic()
        while self.k < n_control - 1:
            if self.k == n_control - 2:  # the next PLANT_Speeds is the last: count from here
                self.sent_before_last = self.sent_before_last or dict(self.tx.sent)
            self.stop.check()
            self._idle_frames()
            self._release_due()
            item = self.io.inbox.get(IDLE_POLL_S if not self.hook else 0.001)
            if item is not None:
                last_heard = time.monotonic()
                self.handle(*item)
                self._poll_watch()
                continue
            self.poll()
            silent = time.monotonic() - last_heard
            if self.k < 0 and silent > self.peer_timeout_s:
                raise PeerLost(f"no plant frame within {self.peer_timeout_s:g} s on "
                               f"{self.io.bus_description}: is plant_node running? "
                               f"({COLD_START_HINT})")
            if self.k >= 0 and silent > self.silence_timeout_s \
                    and self.k >= n_control - 1 - MISSING_END_STEPS:
                return  # the plant finished; its last few frames did not reach us
            if self.k >= 0 and silent > self.peer_timeout_s:
                raise PeerLost(f"plant silent for {silent:.1f} s after step {self.k} "
                               f"of {n_control}")

    def _receiver_now(self) -> int:
        """The receiver's time: monotonic in realtime, the step's in lockstep."""
        return self._clock() if self.realtime else (self.k + 1) * self.loop.control_ns

    def _event_time(self) -> float | None:
        """Simulated time for an event: the step's, and in realtime the wall time since;
        None before the step count is known (a rejoining ECU's first events)."""
        if self.k < 0:
            return None
        return self._fault_time() if self.realtime else self.loop.step_time(self.k)

    def _poll_watch(self) -> None:
        self.watch.poll(self._receiver_now(), self._event_time())  # None: before step 0

    def poll(self) -> None:
        """No frame came for a while: the receiver's timeouts and bursts, and the plant's
        silence, told."""
        self._poll_watch()
        self._idle_silence()
        if self.diag is not None and self.diag.idle():
            self._reset_ecu(self._event_time())

    def _idle_silence(self) -> None:
        """Realtime, no frame for a poll: say once that the plant's data timed out (its
        loss shows here, not at a control step, since there is none without it)."""
        state = self.rx.states[SPEEDS]
        if self._silence_told or not self.realtime or self.k < 0:
            return
        now = self._clock()
        if state.last_good_ns is None or now - state.last_good_ns <= state.timeout_ns:
            return
        self._silence_told = True
        self.events.emit(Kind.RX_TIMEOUT, SPEEDS, timed_out(state, now, self._fault_time()),
                         SILENT_ACTION, conditions=(f"{SPEEDS}.timeout",), failed=True)

    def handle(self, arrived_ns: int, msg: can.Message) -> None:
        """One frame read from the bus at `arrived_ns` (through the in-line faults, if any)."""
        if not self.hook:
            self._handle_frame(arrived_ns, msg)
            return
        for frame in self.hook.receive(msg, self._fault_time()):
            self._handle_frame(arrived_ns, frame)

    def _fault_time(self) -> float:
        """The plant's time as the ECU knows it: its last step plus the wall time since
        (so frames held back by a delay fall due even while no PLANT_Speeds gets through)."""
        since = (self._clock() - self._speeds_ns) / 1e9 if self._speeds_ns else 0.0
        return max(self.k, 0) * self.loop.control_ns / 1e9 + since

    def _release_due(self) -> None:
        if self.hook:
            for frame in self.hook.due(self._fault_time()):
                self._handle_frame(self._clock(), frame)

    def _handle_frame(self, arrived_ns: int, msg: can.Message) -> None:
        # The step clock judges gaps on the kernel's receive time where the bus gives one, so
        # an ECU that was merely starved (frames waiting in its socket) sees no gap.
        self._kernel_ns = int(msg.timestamp * 1e9) if msg.timestamp else arrived_ns
        now = self._clock() if self.realtime else (self.k + 1) * self.loop.control_ns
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
        before = self.k if self.clock.k is None else self.clock.k
        if self.clock.on_heartbeat(self._kernel_ns):
            k = self.clock.k
            self.events.emit(Kind.RESYNC, "PLANT_Heartbeat",
                             f"step count synchronised from the heartbeat phase: k={k}",
                             "answering PLANT_Speeds again",
                             t_s=None if k is None else self.loop.step_time(k))
            if k is not None and k < before:
                self.events.emit(Kind.RESTART, "PLANT",
                                 f"restarted: its step count began again (k={k} after "
                                 f"{before})", "following its new count")

    def _control(self, step: int, now_ns: int, arrived_ns: int) -> None:
        if self.clock.behind(step, self._kernel_ns):
            self.stale_steps += 1  # already answered: a late copy must not move the count
            return
        if self.sent_before_peer is None:
            self.sent_before_peer = dict(self.tx.sent)
        lost = self.clock.lost_sync
        k = self.clock.on_speeds(step, self._kernel_ns)
        self._speeds_ns = self._clock()  # handled now (arrival may be a backlog ago)
        self._silence_told = False
        if self.clock.lost_sync != lost:
            self.events.emit(Kind.SYNC_LOST, SPEEDS, "step count lost: the 8-bit Step may "
                             "have wrapped unseen in a gap, or the heartbeats disagree with it",
                             "safe state until two PLANT_Heartbeats agree on the phase",
                             failed=True, conditions=("safe_state",))
        self.k = self.k if k is None else k
        valid = all(self.rx.valid(n, now_ns) for n in self.ids.values())
        # t as the in-process harness computes it, to the last bit: mode timers compare to it.
        t = self.loop.step_time(max(self.k, 0))
        if self.diag is not None:
            self.diag.apply_pending()  # a step boundary: writes queued since the last step
        usable = self.guard.usable
        command = self.guard.step(self.seen, valid and k is not None, self.identity.mismatch, t)
        if self.guard.usable != usable and (self.guard.safe_entries or self.guard.resyncs):
            self._guard_changed(t, now_ns)
        self.tx.send("ECU_Command", command, step=step)
        self.timing.record(arrived_ns, self._clock())
        if self.realtime:  # in lockstep the plant waits: a late answer is no overrun
            self.overruns.poll(self.timing.overruns, now_ns, t)
        self.laps.mode(self.ecu.mode.name, t, float(self.seen.get("VehicleSpeed", 0.0)))
        while (self.k + 1) // self.laps.steps_per_lap > self.laps.lap:
            self._close_lap(t)
        if not self.realtime:
            self._cyclic_frames(self.k * self.loop.control_ns)
        if self.diag is not None and self.diag.after_step(self._live(t)):
            self._reset_ecu(t)

    def _live(self, t: float) -> LiveValues:
        """The step as the diagnostic server reads it (0x22), one frozen record."""
        ecu = self.ecu
        kp, ki = ecu.fuzzy_gains
        slipping = ecu.mode == Mode.CLUTCH_SLIP or \
            int(self.seen.get("ClutchState", -1)) == self.slipping
        return LiveValues(t, self.case_code, int(ecu.mode),
                          float(self.seen.get("VehicleSpeed", 0.0)), ecu.sliding_surface, kp, ki,
                          self._p99_us, self.timing.overruns, slipping)

    def _reset_ecu(self, t: float | None) -> None:
        """A UDS ECUReset answered: the ECU logic (controllers, mode manager, driver) built
        anew from the configuration; it re-joins the running plant in the mode the plant's
        data calls for. The fault memory, the security state and the bus stay."""
        assert self.diag is not None
        self.ecu = self.guard.ecu = Ecu(*self._ecu_build)
        self.ecu_resets += 1
        if self.guard.usable and t is not None:
            mode = resync_mode(self.ecu, self.seen, t, self.guard.clutch_locked)
            action = f"controllers rebuilt from the configuration, resuming in {mode.name}"
        else:
            action = ("controllers rebuilt from the configuration; the safe state until the "
                      "plant's data is valid")
        self.diag.restarted()
        self.events.emit(Kind.RESTART, "ECU", f"logic restarted by a UDS ECUReset "
                         f"({self.diag.reset_name})", action, t_s=t)

    def _monitor(self) -> None:
        """The fault monitors on the receivers' state (at ECU_Status's cycle, once the plant
        was heard: waiting for it at start-up is no fault)."""
        if self.diag is None or self.k < 0:
            return
        self._p99_us = self.timing.binned_percentile_ns(99) / 1e3
        now = self._receiver_now()
        safe = not self.guard.usable and self.guard.safe_entries > 0
        t = self._event_time() or 0.0
        context = FaultContext(t, int(self.ecu.mode), float(self.seen.get("VehicleSpeed", 0.0)))
        mismatch = None if self.identity.peer_hash is None else self.identity.mismatch
        self.diag.monitor(context, self.rx.states, now, safe, self.guard.safe_entries,
                          mismatch, self.timing.overruns, self.k,
                          self._why_safe(now)[0] if safe else None)

    def _guard_changed(self, t: float, now_ns: int) -> None:
        """The safe state entered or left (not at start-up): one event, why and what now."""
        data = tuple(f"{n}.timeout" for n in DATA)
        if not self.guard.usable:
            self._safe_since = t
            subject, cause = self._why_safe(now_ns)
            self.events.emit(Kind.SAFE_STATE, subject, cause, SAFE_ACTION, t_s=t,
                             conditions=("safe_state", *data), failed=True)
            return
        mode = self.guard.resumed_in.name if self.guard.resumed_in is not None else "EV"
        self.events.emit(Kind.SAFE_STATE_LEFT, "PLANT",
                         f"data valid again after {t - self._safe_since:.3f} s in the safe "
                         "state", f"mode re-synchronised to {mode} at "
                         f"{float(self.seen.get('VehicleSpeed', 0.0)):.1f} km/h", t_s=t,
                         conditions=("safe_state", *data), failed=False)

    def _why_safe(self, now_ns: int) -> tuple[str, str]:
        """(subject, cause) of a safe-state entry."""
        if self.identity.mismatch:
            return "PLANT_Heartbeat", "refused: the plant runs another DBC (its DbcHash)"
        if not self.clock.synchronised:
            return SPEEDS, "step count not known (waiting for the heartbeat phase)"
        for name in self.ids.values():
            state = self.rx.states[name]
            if state.valid(now_ns):
                continue
            if state.fault == "timeout":  # wall time: a stalled plant's steps stood still
                return name, (f"timed out (no frame for {state.last_gap_ns / 1e6:.0f} ms, "
                              f"{TIMEOUT_CYCLES} cycles allowed)")
            return name, f"not valid ({state.fault or 'no frame yet'}: recovering)"
        return SPEEDS, "not valid"

    def _close_lap(self, t: float) -> None:
        safe, told = self.guard.safe_entries, sum(self.io.event_log.counts.values())
        self.laps.close(t, lateness=self.timing.close_window(),
                        safe_entries=safe - self._lap_marks[0], events=told - self._lap_marks[1],
                        aborts=self.ecu.modes.aborts)
        self._lap_marks = (safe, told)

    def _idle_frames(self) -> None:
        """Realtime: cyclic frames on the wall clock. Lockstep: heartbeats until the first step."""
        if self.realtime:
            self._cyclic_frames(self._clock() - self.t0_ns)
        elif self.k < 0 and self.announce_due.due(self._clock() - self.t0_ns):
            self._send_heartbeat()  # so a plant that starts later hears someone is there

    def _cyclic_frames(self, clock_ns: int) -> None:
        if self.status_due.due(clock_ns):
            # beyond the DBC's range the encoder saturates Overruns, and counts it
            status = {"Case": self.case_code, "SlidingVariable": 0.0, "EngineSpeedTarget": 0.0,
                      **self.guard.status(), "Overruns": self.timing.overruns}
            self.tx.send("ECU_Status", status)
            self._monitor()
        if self.heartbeat_due.due(clock_ns):
            self._send_heartbeat()

    def _send_heartbeat(self) -> None:
        self.tx.send("ECU_Heartbeat", heartbeat(self.io.dbc))

    @property
    def ended_in_safe_state(self) -> bool:
        return not self.guard.usable

    def summary(self, clock: str, case: str) -> dict[str, Any]:
        timing: dict[str, Any] = dict(self.timing.summary())
        timing.update(response_p99_us=timing["lateness_p99_us"], wall_s=self.wall.seconds(),
                      paced=self.realtime, period_us=self.loop.control_ns / 1e3,
                      warm_up=self.warm_up)
        return {"node": "ecu", "clock": clock, "case": case, "control_steps": self.k + 1,
                "wall_s": self.wall.seconds(), "timing": timing,
                "ended_in_safe_state": self.ended_in_safe_state, "laps": self.laps.summary(),
                "bus": {**self.tx.summary(),
                        "sent_before_peer": self.sent_before_peer or {},
                        "sent_before_last_step": self.sent_before_last or {},
                        "receive_errors": dict(self.io.inbox.errors),
                        **self.rx.summary(self.now_ns)},
                "safety": {**self.guard.summary(), "clock_resyncs": self.clock.resyncs,
                           "stale_steps": self.stale_steps, "lost_sync": self.clock.lost_sync,
                           "synchronised": self.clock.synchronised,
                           "dbc_identity": self.identity.summary()},
                "faults": {**self.hook.counts, "by_message": self.hook.by_message}
                if self.hook else None,
                "diagnostics": None if self.diag is None else
                {**self.diag.summary(), "ecu_resets": self.ecu_resets}}
