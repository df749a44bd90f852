"""The plant node: the Plant model stepped at 1 ms, wired to the ECU by the DBC's frames only.

Each control step j (the DBC's control period, a whole number of 1 ms plant steps) the plant
sends PLANT_Torques then PLANT_Speeds (Step = j modulo the Step range) from its measurements,
its cyclic PLANT_Status and PLANT_Heartbeat when due (DBC cycle times, on simulated time), and
steps the model with the latest valid ECU_Command.

- lockstep: after sending step j's frames it waits (bounded, wall clock only as a watchdog)
  for the ECU_Command with Step j, then steps the plant steps of one control step. The order
  is the in-process one: measurements -> encode -> decode -> ECU -> encode -> decode -> steps.
- realtime: a `Pacer` on absolute 1 ms deadlines; whatever command is valid at a tick is used.

Safe state (plant_node.safety): without a valid command the plant holds the last one for the
receiver's timeout (3 ECU_Command cycles), then ramps engine and motor torque to zero and opens
the clutch, flagging CommandTimeout in PLANT_Status; it resumes when valid commands return. An
ECU_Heartbeat whose DbcHash differs from ours (DbcIdentity) makes it refuse at once.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from typing import Any

from hevhil.canio.own_frames import another_bench
from hevhil.protocol.codec import Decoder
from hevhil.protocol.receiver import TIMEOUT_CYCLES
from hevhil.runtime import metrics
from hevhil.runtime.clock import LatenessStats, Pacer, WallClock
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
from hevhil.runtime.stop import WAIT_SLICE_S, request
from hevhil.runtime.trace import Trace
from hevhil.runtime.warm_up import codec_first_calls, prepare
from hevhil.runtime.watch import OverrunWatch, ReceiveWatch
from plant_node.plant import Plant
from plant_node.safety import CommandGuard, GuardState

NODE = "PLANT"
PROGRESS_S = 1.0  # a progress line per simulated second
COMMAND = "ECU_Command"
STATUS_ONLY = "status only: nothing is actuated from it"
PEER_LOST = "the plant acts on ECU_Command alone: its timeout decides the safe state"
LATE_STEPS = "the late steps run back to back: simulated time keeps its grid, frames go late"

log = logging.getLogger(__name__)


class PlantNode:
    """One run of the plant on a started bus; `run_lockstep` or `run_realtime`, then `summary`."""

    def __init__(self, started: Started, peer_timeout_s: float, n_control: int = 0) -> None:
        self.io = started
        scenario = started.config.scenario
        self.loop = started.timing
        self.cycle = DriveCycle(scenario.drive_cycle)
        self.slope = math.atan(scenario.slope_percent / 100.0)
        self.plant = Plant(started.config.vehicle, initial_speed_kmh=self.cycle.initial_kmh)
        self.plant.warm_up()  # the compiled step loaded before the first frame, not in it
        dbc = started.dbc
        self.events = started.events
        self.events.sim_time = lambda: self.plant.t
        self.tx = Transmitter(started, NODE)
        self.command_id = dbc.message(COMMAND).frame_id
        self.step_modulo = dbc.step_modulo
        self.status_due = Cyclic(dbc.cycle_ns("PLANT_Status"))
        self.heartbeat_due = Cyclic(dbc.cycle_ns("PLANT_Heartbeat"))
        self.peer_timeout_s = peer_timeout_s
        self.trace = Trace()
        self.timing = LatenessStats(self.loop.plant_ns)
        self.command_timeout = False
        self.guard = CommandGuard(TIMEOUT_CYCLES * dbc.cycle_ns(COMMAND), safe_command(dbc))
        self.safe_action = (f"safe state, torque ramp to 0 at {self.guard.ramp_nm_per_s:g} Nm/s, "
                            "clutch open")
        self.identity = DbcIdentity(dbc, "ECU_Heartbeat", self.events)
        self.progress_steps = round(PROGRESS_S / self.loop.plant_dt)
        self.hook = FaultHook(started.faults, dbc, NODE, self.cycle.lap_time) \
            if started.faults else None
        lap_steps = round(self.cycle.lap_s / self.loop.plant_dt)
        laps = max(1, -(-n_control * self.loop.steps_per_control // lap_steps))
        self.laps = Laps("plant", self.cycle.lap_s, lap_steps, laps, log)
        self._modes = dbc.enum("DriveMode")
        self._mode = -1
        self._lap_marks = (0, 0)  # safe-state entries and events when the lap began
        self.overruns = OverrunWatch(self.events, LATE_STEPS)
        self.stop = request()
        self.wall = WallClock(lambda: self.laps.finish())
        self.steps_done = 0
        self.now_ns = 0  # receiver time of the last step: simulated (lockstep) or monotonic
        self._safe_since = 0.0
        self._before_start: Decoder | None = None
        self.warm_up: str | None = None  # what the real-time warm-up did (None: lockstep)
        self._receiver(0)

    @property
    def wall_s(self) -> float:
        return self.wall.seconds()

    def _receiver(self, start_ns: int) -> None:
        """A new receiver (its time starting at `start_ns`) and the watch of its states."""
        self.rx = Decoder(self.io.dbc, NODE, start_ns=start_ns)
        self.watch = ReceiveWatch(self.rx.states, self.events, peer="ECU",
                                  heartbeat="ECU_Heartbeat", gated={COMMAND},
                                  actions={"ECU_Status": STATUS_ONLY}, ignored=self.rx.ignored,
                                  peer_lost_action=PEER_LOST)

    # -- the two clocks -----------------------------------------------------------------
    def run_lockstep(self, n_control: int) -> None:
        self.await_peer()
        control_ns, steps = self.loop.control_ns, self.loop.steps_per_control
        with self.wall:
            for j in range(n_control):
                self.stop.check()
                now = self.now_ns = j * control_ns
                self._send_control(j)
                self._send_cyclic(now)
                command = self._guarded(self._await_command(j, now), now, control_ns / 1e9)
                for _ in range(steps):
                    self._step(command)
                self.watch.poll(now, now / 1e9)  # lockstep: receiver time is simulated

    def run_realtime(self, n_control: int, pacer: Pacer | None = None) -> None:
        """Paced plant steps for `n_control` control steps (`pacer`: the 1 ms one, or a
        benchmark's instrumented one)."""
        self.warm_up = prepare(self._first_calls)
        log.info("%s", self.warm_up)
        self.await_peer()
        pacer = pacer or Pacer(self.loop.plant_ns)
        self.timing = pacer.stats
        pacer.start()
        self._receiver(pacer.t0_ns)
        with self.wall.from_ns(pacer.t0_ns):
            for tick in range(n_control * self.loop.steps_per_control):
                pacer.wait()
                self.stop.check()
                self.tick(tick, time.monotonic_ns())

    def tick(self, tick: int, now_ns: int) -> None:
        """One paced plant step (number `tick`) at receiver time `now_ns`: what came in, the
        frames due, the step with the command in force, and what the receiver tells."""
        self.now_ns, t = now_ns, self.plant.t
        self._receive_pending(now_ns)
        control = tick % self.loop.steps_per_control == 0
        if control:
            self._send_control(tick // self.loop.steps_per_control)
        self._send_cyclic(tick * self.loop.plant_ns)
        self._step(self._current_command(now_ns))
        if control:  # told at the tick's own time, the time `now_ns` was read at
            self.watch.poll(now_ns, t)
            self.overruns.poll(self.timing.overruns, now_ns, t)

    # -- start-up -----------------------------------------------------------------------
    def _first_calls(self) -> None:
        """The warm-up's calls: the codec's, then a step and the cyclic frames' values on a
        copy of the plant (the run's own plant, codecs and trace are untouched)."""
        codec_first_calls(self.io.dbc, NODE)
        plant = copy.deepcopy(self.plant)
        plant.step(self.guard.safe, self.loop.plant_dt, slope=self.slope)
        Trace().record(plant.t, self.cycle.speed_kmh(plant.t), plant.measurements(),
                       self.guard.safe)

    def await_peer(self) -> None:
        """Wait for the ECU's heartbeat, so step 0 is not sent before anyone listens; an
        ECU_Command meanwhile is another bench's (an ECU answers only PLANT_Speeds)."""
        probe = self._before_start = Decoder(self.io.dbc, NODE, start_ns=time.monotonic_ns())
        heartbeat_id = self.io.dbc.message("ECU_Heartbeat").frame_id
        deadline = time.monotonic() + self.peer_timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            self.stop.check()
            item = self.io.inbox.get(min(remaining, WAIT_SLICE_S))
            if item is None:
                continue
            arrived, msg = item
            if msg.arbitration_id == self.command_id:  # we sent no step: it answers another
                raise another_bench("an ECU_Command before this plant sent its first step, "
                                    "answering another plant", self.io.bus_where)
            if probe.decode(msg, arrived) is not None and msg.arbitration_id == heartbeat_id:
                self.identity.check(probe.last.get("ECU_Heartbeat"))
                return
        raise PeerLost(f"no ECU_Heartbeat within {self.peer_timeout_s:g} s on "
                       f"{self.io.bus_description}: is ecu_node running on the same bus? "
                       f"({COLD_START_HINT})")

    # -- frames -------------------------------------------------------------------------
    def _send_control(self, j: int) -> None:
        measurements = self.plant.measurements()
        self.tx.send("PLANT_Torques", measurements)
        self.tx.send("PLANT_Speeds", measurements, step=j)

    def _send_cyclic(self, sim_ns: int) -> None:
        if self.status_due.due(sim_ns):
            self.tx.send("PLANT_Status", {
                **self.plant.measurements(),
                "CommandTimeout": int(self.command_timeout),
                "DbcMismatch": int(self.identity.mismatch),
                # beyond the DBC's range the encoder saturates them, and counts it
                "Overruns": self.timing.overruns, "LatenessMax": self.timing.max_ns / 1e6})
        if self.heartbeat_due.due(sim_ns):
            self.tx.send("PLANT_Heartbeat", heartbeat(self.io.dbc))

    def _await_command(self, j: int, now_ns: int) -> dict[str, float]:
        """The ECU_Command answering step j (lockstep); PeerLost if it does not come."""
        deadline = time.monotonic() + self.peer_timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            item = self.io.inbox.get(min(remaining, WAIT_SLICE_S))
            if item is None:
                self.stop.check()
                continue
            values = self.rx.decode(item[1], now_ns)
            if (values is not None and item[1].arbitration_id == self.command_id
                    and values["Step"] == j % self.step_modulo):
                return values
        raise PeerLost(f"lockstep: no ECU_Command for step {j} within "
                       f"{self.peer_timeout_s:g} s (ECU stopped or frames lost)")

    def _receive_pending(self, now_ns: int) -> None:
        frames = [msg for _arrived, msg in self.io.inbox.drain()]
        if self.hook:  # in-line faults, on simulated time (the plan's: the time in the lap)
            t = self.plant.t
            frames = [out for msg in frames for out in self.hook.receive(msg, t)]
            frames += self.hook.due(t)
        for msg in frames:
            self.rx.decode(msg, now_ns)

    def _current_command(self, now_ns: int) -> dict[str, float]:
        return self._guarded(self.rx.last.get(COMMAND), now_ns, self.loop.plant_dt)

    def _guarded(self, command: dict[str, float] | None, now_ns: int,
                 dt_s: float) -> dict[str, float]:
        """What to actuate: the safety guard on the latest command and the DBC identity."""
        self.identity.check(self.rx.last.get("ECU_Heartbeat"))
        state = self.rx.states[COMMAND]
        before = self.guard.state
        out = self.guard.step(command, state.valid(now_ns), state.last_good_ns, now_ns, dt_s,
                              refuse=self.identity.mismatch)
        self.command_timeout = self.guard.timeout_flag
        if self.guard.state is not before:
            self._guard_changed(before, now_ns)
        return out

    def _guard_changed(self, before: GuardState, now_ns: int) -> None:
        """The safe state entered or left: one event, saying why and what the plant does."""
        t = self.plant.t
        if self.guard.state is GuardState.SAFE:
            self._safe_since = t
            self.events.emit(Kind.SAFE_STATE, COMMAND, self._why_safe(now_ns, t),
                             self.safe_action, conditions=("safe_state", f"{COMMAND}.timeout"),
                             failed=True)
        elif before is GuardState.SAFE:
            self.events.emit(Kind.SAFE_STATE_LEFT, COMMAND,
                             f"valid again after {t - self._safe_since:.3f} s in the safe state",
                             "actuating the ECU's commands", failed=False,
                             conditions=("safe_state", f"{COMMAND}.timeout"))

    def _why_safe(self, now_ns: int, t: float) -> str:
        if self.identity.mismatch:
            return "refused: the ECU runs another DBC (its heartbeat's DbcHash)"
        state = self.rx.states[COMMAND]
        age_ns = now_ns - (state.last_good_ns if state.last_good_ns is not None else now_ns)
        last = f"last valid at {t - age_ns / 1e9:.3f} s"
        if state.fault in (None, "timeout"):
            return f"timed out ({TIMEOUT_CYCLES} cycles, {last})"
        return f"not valid for {age_ns / 1e6:.1f} ms (after a {state.fault} counter; {last})"

    # -- the model ----------------------------------------------------------------------
    def _step(self, command: dict[str, float]) -> None:
        self.plant.step(command, self.loop.plant_dt, slope=self.slope)
        self.steps_done += 1
        t = self.plant.t
        measurements = self.plant.measurements()
        if self.laps.lap == 0:  # the scenario's own lap: the paper's metrics come from it
            self.trace.record(t, self.cycle.speed_kmh(t), measurements, command)
        mode = int(command["DriveMode"])
        if mode != self._mode:
            self._mode = mode
            self.laps.mode(self._modes(mode).name, t, measurements["VehicleSpeed"])
        if self.steps_done % self.progress_steps == 0:
            log.info("t=%.0f s v=%.1f km/h clutch=%d overruns=%d", t,
                     measurements["VehicleSpeed"], measurements["ClutchState"],
                     self.timing.overruns)
        if self.laps.step(self.steps_done):
            self._close_lap(t)

    def _close_lap(self, t: float) -> None:
        safe, told = len(self.guard.latencies_ns), sum(self.io.event_log.counts.values())
        self.laps.close(t, lateness=self.timing.close_window() if self.timing.count else None,
                        safe_entries=safe - self._lap_marks[0], events=told - self._lap_marks[1])
        self._lap_marks = (safe, told)

    @property
    def ended_in_safe_state(self) -> bool:
        """No command of the ECU's actuated at the end: its safe state (or none ever came)."""
        return self.guard.state in (GuardState.SAFE, GuardState.NONE)

    def summary(self, clock: str, case: str) -> dict[str, Any]:
        """Metrics, timing and bus counters of the run so far (JSON-friendly)."""
        arrays = self.trace.arrays()
        result: dict[str, Any] = {"node": "plant", "clock": clock, "case": case,
                                  "plant_steps": self.steps_done,
                                  "simulated_s": self.steps_done * self.loop.plant_dt,
                                  "wall_s": self.wall_s,
                                  "unconverged_events": self.plant.unconverged_events}
        if len(self.trace) > 1:
            result["metrics"] = metrics.compute(arrays)
            error_kmh = (arrays["v"] - arrays["v_target"]) * 3.6
            result["tracking"] = {"max_speed_error_kmh": float(abs(error_kmh).max()),
                                  "final_speed_kmh": float(arrays["v"][-1] * 3.6),
                                  "final_target_kmh": float(arrays["v_target"][-1] * 3.6)}
            result["final"] = self.plant.measurements()
        timing: dict[str, Any] = dict(self.timing.summary())
        if not self.timing.count:  # lockstep: no deadlines, so no lateness to speak of
            timing.update({k: None for k in timing if k.startswith("lateness")}, overruns=None,
                          overruns_first_s=None)
        wall_s = self.wall_s
        timing.update(steps=self.steps_done, paced=bool(self.timing.count), wall_s=wall_s,
                      steps_per_s=self.steps_done / wall_s if wall_s > 0 else None,
                      warm_up=self.warm_up)
        result["timing"] = timing
        result["safety"] = {**self.guard.summary(), "dbc_identity": self.identity.summary()}
        result["ended_in_safe_state"] = self.ended_in_safe_state
        if self.hook:
            result["faults"] = {**self.hook.counts, "by_message": self.hook.by_message}
        before = {} if self._before_start is None else {
            name: state.received for name, state in self._before_start.states.items()}
        result["bus"] = {**self.tx.summary(),
                         "receive_errors": dict(self.io.inbox.errors),
                         "received_before_start": before,
                         **self.rx.summary(self.now_ns)}
        result["laps"] = self.laps.summary()
        return result
