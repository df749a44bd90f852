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

import logging
import math
import time
from typing import Any

from hevhil.protocol.codec import Decoder
from hevhil.protocol.receiver import TIMEOUT_CYCLES
from hevhil.runtime import metrics
from hevhil.runtime.clock import LatenessStats, Pacer
from hevhil.runtime.drive_cycle import DriveCycle
from hevhil.runtime.fault_plan import FaultHook
from hevhil.runtime.node_cli import PeerLost
from hevhil.runtime.nodes import Cyclic, DbcIdentity, Started, Transmitter, heartbeat, safe_command
from hevhil.runtime.trace import Trace
from plant_node.plant import Plant
from plant_node.safety import CommandGuard

NODE = "PLANT"
PROGRESS_S = 1.0  # a progress line per simulated second

log = logging.getLogger(__name__)


class PlantNode:
    """One run of the plant on a started bus; `run_lockstep` or `run_realtime`, then `summary`."""

    def __init__(self, started: Started, peer_timeout_s: float) -> None:
        self.io = started
        scenario = started.config.scenario
        self.loop = started.timing
        self.cycle = DriveCycle(scenario.drive_cycle)
        self.slope = math.atan(scenario.slope_percent / 100.0)
        self.plant = Plant(started.config.vehicle, initial_speed_kmh=self.cycle.initial_kmh)
        dbc = started.dbc
        self.tx = Transmitter(started, NODE)
        self.rx = Decoder(dbc, NODE)
        self.command_id = dbc.message("ECU_Command").frame_id
        self.step_modulo = dbc.step_modulo
        self.status_due = Cyclic(dbc.cycle_ns("PLANT_Status"))
        self.heartbeat_due = Cyclic(dbc.cycle_ns("PLANT_Heartbeat"))
        self.peer_timeout_s = peer_timeout_s
        self.trace = Trace()
        self.timing = LatenessStats(self.loop.plant_ns)
        self.command_timeout = False
        self.guard = CommandGuard(TIMEOUT_CYCLES * dbc.cycle_ns("ECU_Command"), safe_command(dbc))
        self.identity = DbcIdentity(dbc, "ECU_Heartbeat")
        self.progress_steps = round(PROGRESS_S / self.loop.plant_dt)
        self.hook = FaultHook(started.faults, dbc, NODE) if started.faults else None
        self.steps_done = 0
        self.wall_s = 0.0
        self.now_ns = 0  # receiver time of the last step: simulated (lockstep) or monotonic

    # -- the two clocks -----------------------------------------------------------------
    def run_lockstep(self, n_control: int) -> None:
        self.await_peer()
        wall0 = time.monotonic()
        control_ns, steps = self.loop.control_ns, self.loop.steps_per_control
        for j in range(n_control):
            now = self.now_ns = j * control_ns
            self._send_control(j)
            self._send_cyclic(now)
            command = self._guarded(self._await_command(j, now), now, control_ns / 1e9)
            for _ in range(steps):
                self._step(command)
        self.wall_s = time.monotonic() - wall0

    def run_realtime(self, n_control: int, pacer: Pacer | None = None) -> None:
        """Paced plant steps for `n_control` control steps (`pacer`: the 1 ms one, or a
        benchmark's instrumented one)."""
        self.await_peer()
        pacer = pacer or Pacer(self.loop.plant_ns)
        self.timing = pacer.stats
        pacer.start()
        self.rx = Decoder(self.io.dbc, NODE, start_ns=pacer.t0_ns)
        steps = self.loop.steps_per_control
        for tick in range(n_control * steps):
            pacer.wait()
            now = self.now_ns = time.monotonic_ns()
            self._receive_pending(now)
            if tick % steps == 0:
                self._send_control(tick // steps)
            self._send_cyclic(tick * self.loop.plant_ns)
            self._step(self._current_command(now))
        self.wall_s = (time.monotonic_ns() - pacer.t0_ns) / 1e9

    # -- start-up -----------------------------------------------------------------------
    def await_peer(self) -> None:
        """Wait for the ECU's heartbeat, so step 0 is not sent before anyone listens."""
        probe = Decoder(self.io.dbc, NODE, start_ns=time.monotonic_ns())
        heartbeat_id = self.io.dbc.message("ECU_Heartbeat").frame_id
        deadline = time.monotonic() + self.peer_timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            item = self.io.inbox.get(remaining)
            if item is None:
                break
            arrived, msg = item
            if probe.decode(msg, arrived) is not None and msg.arbitration_id == heartbeat_id:
                self.identity.check(probe.last.get("ECU_Heartbeat"))
                return
        raise PeerLost(f"no ECU_Heartbeat within {self.peer_timeout_s:g} s on "
                       f"{self.io.bus_description}: is ecu_node running on the same bus?")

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
            item = self.io.inbox.get(remaining)
            if item is None:
                break
            values = self.rx.decode(item[1], now_ns)
            if (values is not None and item[1].arbitration_id == self.command_id
                    and values["Step"] == j % self.step_modulo):
                return values
        raise PeerLost(f"lockstep: no ECU_Command for step {j} within "
                       f"{self.peer_timeout_s:g} s (ECU stopped or frames lost)")

    def _receive_pending(self, now_ns: int) -> None:
        frames = [msg for _arrived, msg in self.io.inbox.drain()]
        if self.hook:  # in-line faults, on simulated time
            t = self.plant.t
            frames = [out for msg in frames for out in self.hook.receive(msg, t)]
            frames += self.hook.due(t)
        for msg in frames:
            self.rx.decode(msg, now_ns)

    def _current_command(self, now_ns: int) -> dict[str, float]:
        return self._guarded(self.rx.last.get("ECU_Command"), now_ns, self.loop.plant_dt)

    def _guarded(self, command: dict[str, float] | None, now_ns: int,
                 dt_s: float) -> dict[str, float]:
        """What to actuate: the safety guard on the latest command and the DBC identity."""
        self.identity.check(self.rx.last.get("ECU_Heartbeat"))
        state = self.rx.states["ECU_Command"]
        out = self.guard.step(command, state.valid(now_ns), state.last_good_ns, now_ns, dt_s,
                              refuse=self.identity.mismatch)
        self.command_timeout = self.guard.timeout_flag
        return out

    # -- the model ----------------------------------------------------------------------
    def _step(self, command: dict[str, float]) -> None:
        self.plant.step(command, self.loop.plant_dt, slope=self.slope)
        self.steps_done += 1
        t = self.plant.t
        measurements = self.plant.measurements()
        self.trace.record(t, self.cycle.speed_kmh(t), measurements, command)
        if self.steps_done % self.progress_steps == 0:
            log.info("t=%.0f s v=%.1f km/h clutch=%d overruns=%d", t,
                     measurements["VehicleSpeed"], measurements["ClutchState"],
                     self.timing.overruns)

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
        if not self.timing.samples:  # lockstep: no deadlines, so no lateness to speak of
            timing.update({k: None for k in timing if k.startswith("lateness")}, overruns=None)
        timing.update(steps=self.steps_done, paced=bool(self.timing.samples),
                      steps_per_s=self.steps_done / self.wall_s if self.wall_s > 0 else None)
        result["timing"] = timing
        result["safety"] = {**self.guard.summary(), "dbc_identity": self.identity.summary()}
        if self.hook:
            result["faults"] = dict(self.hook.counts)
        result["bus"] = {**self.tx.summary(),
                         "receive_errors": dict(self.io.inbox.errors),
                         **self.rx.summary(self.now_ns)}
        return result
