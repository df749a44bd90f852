"""The ECU's safe state and its way back: pure wrappers around `Ecu`, time passed in.

`EcuGuard.step(seen, usable, mismatch, t)`:
- not usable (plant data invalid, step count not synchronised, or the DBC identity check
  failed): the Ecu is stepped with no measurements (its mode manager goes SAFE) and, whatever
  it returns, the command sent is the safe one the node builds from the DBC (zero torque,
  clutch open, no starter, no ignition, DriveMode SAFE). ECU_Status carries PlantDataInvalid /
  DbcMismatch.
- usable again: before the first step the mode is re-synchronised with the plant's reported
  state. A clutch the plant still reports LOCKED above the EV threshold resumes HYBRID
  (a short outage need not abort the engagement); anything else resumes EV and the mode
  manager's own transitions start the engine and engage again when the speed calls for it.
  `Ecu.resync(mode, t)` does the switch (HYBRID resumes at the full clamp).

`StepClock` turns the plant's Step into the absolute control step k (`StepPhase` holds what
it needs from the DBC; figures below are the shipped DBC's: an 8-bit Step, 2 ms control steps,
a 1 s heartbeat). It unwraps modulo 256 while frames keep coming; a node that joins a run
under way (`--rejoin`) or that lost PLANT_Speeds for longer than `lost_sync_ns` (the count
could have wrapped) is not synchronised until two heartbeats agree on the phase: the plant
sends PLANT_Heartbeat at whole heartbeat cycles of simulated time, right after that step's
PLANT_Speeds, so k = 0 (mod 500) and k = Step (mod 256), unique modulo lcm(256, 500) = 32,000
steps (64 s). If that PLANT_Speeds was lost, the last Step seen is 1-3 below a multiple of
gcd(256, 500) = 4 and has no phase at all; a wrong phase after more losses is caught by the
second heartbeat, which must agree (+500 steps). After a loss the candidate nearest to the old
count plus the wall time elapsed is taken, so only a rejoin needs the run to be under 64 s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from ecu_node.ecu import Ecu
from ecu_node.mode_manager import Mode

# A gap longer than this share of one Step wrap might hide a wrap (with the shipped DBC 400 ms
# of 512 ms): the margin is a busy host's jitter.
LOST_SYNC_SHARE = (25, 32)


@dataclass(frozen=True)
class StepPhase:
    """What the step clock needs from the DBC: the Step range, the plant heartbeat's cycle in
    control steps, and the control period."""

    modulo: int  # Step values (256)
    heartbeat_steps: int  # control steps per PLANT_Heartbeat (500)
    control_ns: int

    @property
    def period(self) -> int:
        """Steps after which Step and the heartbeat phase repeat together (32,000)."""
        return math.lcm(self.modulo, self.heartbeat_steps)

    @property
    def lost_sync_ns(self) -> int:
        share, of = LOST_SYNC_SHARE
        return self.modulo * self.control_ns * share // of

    @property
    def max_back(self) -> int:
        """A Step this far "ahead" modulo the range is really behind: stale or replayed."""
        return self.modulo // 2


def phase_step(step: int, phase: StepPhase) -> int | None:
    """The k in [0, period) with k = 0 (mod heartbeat) and k = step (mod Step range); None if
    none is (only Steps divisible by gcd(heartbeat, range) can carry a heartbeat)."""
    for k in range(0, phase.period, phase.heartbeat_steps):
        if k % phase.modulo == step % phase.modulo:
            return k
    return None


class StepClock:
    """Absolute control step from the Step; `k` is None while not synchronised."""

    def __init__(self, phase: StepPhase, synchronised: bool = True,
                 realtime: bool = True) -> None:
        self.phase = phase
        self.k: int | None = -1 if synchronised else None
        self.realtime = realtime
        self.resyncs = 0
        self._last_step: int | None = None
        self._last_ns: int | None = None
        self._pending: int | None = None
        self._lost: tuple[int, int] | None = None  # (k, ns) when synchronisation was lost
        self._misses = 0  # heartbeats in a row that did not follow a k = 0 (mod 500)
        self.lost_sync = 0

    @property
    def synchronised(self) -> bool:
        return self.k is not None

    def behind(self, step: int, arrived_ns: int) -> bool:
        """A Step at or before the present one: a late or replayed frame, not to be answered
        (unwrapping it would jump the count ahead by up to 255 steps). The receiver's counter
        check lets one through after it re-synchronised on an older replay. After a long
        silence (a restarted plant counts from 0 again) nothing is behind."""
        if self.k is None or self.k < 0 or self._lost_sync(arrived_ns):
            return False
        modulo = self.phase.modulo
        return not 0 < (step - self.k) % modulo < modulo - self.phase.max_back

    def _lost_sync(self, arrived_ns: int) -> bool:
        return self.realtime and self._last_ns is not None and \
            arrived_ns - self._last_ns > self.phase.lost_sync_ns

    def on_speeds(self, step: int, arrived_ns: int) -> int | None:
        """The absolute k of a PLANT_Speeds with this Step, or None if not synchronised."""
        modulo = self.phase.modulo
        stalled = self.k is not None and (step - self.k) % modulo == 1
        if self.k is not None and self._lost_sync(arrived_ns) and not stalled:
            self._unsync()  # the Step may have wrapped unseen
        self._last_step, self._last_ns = step, arrived_ns
        if self.k is None:
            return None
        self.k = step if self.k < 0 else self.k + (step - self.k) % modulo
        return self.k

    def on_heartbeat(self, arrived_ns: int) -> bool:
        """A PLANT_Heartbeat arrived; True when it just synchronised the clock."""
        if self._last_ns is None or self._last_step is None:
            return False
        if self.k is not None:
            self._audit()
            return False
        phase = self.phase
        k = phase_step(self._last_step, phase)
        agreed = k is not None and self._pending is not None and \
            k == (self._pending + phase.heartbeat_steps) % phase.period
        self._pending = k
        if agreed:
            assert k is not None
            self.k = k if self._lost is None else _nearest(k, *self._lost, arrived_ns, phase)
            self.resyncs += 1
        return agreed


    def _audit(self) -> None:
        """Synchronised: a heartbeat follows a step k = 0 (mod 500). Two in a row that do not
        (one may follow a lost PLANT_Speeds) mean the count is wrong: synchronise again."""
        assert self.k is not None
        self._misses = 0 if self.k % self.phase.heartbeat_steps == 0 else self._misses + 1
        if self._misses >= 2:
            self._unsync()

    def _unsync(self) -> None:
        assert self.k is not None and self._last_ns is not None
        self._lost = (self.k, self._last_ns)
        self.k, self._pending, self._misses = None, None, 0
        self.lost_sync += 1


def _nearest(k_phase: int, k_lost: int, lost_ns: int, now_ns: int, phase: StepPhase) -> int:
    """The k = k_phase (mod period) nearest to the count the plant should have reached now."""
    estimate = k_lost + (now_ns - lost_ns) / phase.control_ns
    return k_phase + phase.period * max(0, round((estimate - k_phase) / phase.period))


def resync_mode(ecu: Ecu, seen: Mapping[str, float], t: float, clutch_locked: int) -> Mode:
    """Set the Ecu's mode to what the plant reports before its first step with data again
    (`clutch_locked`: the DBC's ClutchState LOCKED)."""
    p = ecu.cal.mode
    locked = int(seen.get("ClutchState", 0)) == clutch_locked
    fast = float(seen.get("VehicleSpeed", 0.0)) >= p.v_on - p.hysteresis
    mode = Mode.HYBRID if locked and fast else Mode.EV
    ecu.resync(mode, t)
    return mode


class EcuGuard:
    """Gates the Ecu's output on valid plant data and the DBC identity; counts what it did."""

    def __init__(self, ecu: Ecu, safe_output: Mapping[str, float], clutch_locked: int) -> None:
        self.ecu = ecu
        self.safe_output = dict(safe_output)
        self.clutch_locked = clutch_locked
        self.usable = False
        self.mismatch = False
        self.safe_entries = 0
        self.resyncs: dict[str, int] = {}
        self.resumed_in: Mode | None = None  # the mode of the last re-synchronisation
        self._ever_usable = False

    def step(self, seen: Mapping[str, float], usable: bool, mismatch: bool,
             t: float) -> dict[str, float]:
        """ECU_Command signals for step time t."""
        self.mismatch = mismatch
        ok = usable and not mismatch
        if ok and not self.usable and self._ever_usable:
            mode = self.resumed_in = resync_mode(self.ecu, seen, t, self.clutch_locked)
            self.resyncs[mode.name] = self.resyncs.get(mode.name, 0) + 1
        if not ok and self.usable:
            self.safe_entries += 1
        self.usable, self._ever_usable = ok, self._ever_usable or ok
        if not ok:
            self.ecu.step({}, t)  # its mode manager goes SAFE; the output is ours
            return dict(self.safe_output)
        return self.ecu.step(seen, t)

    def status(self) -> dict[str, float]:
        """ECU_Status signals, the flags from the guard's view."""
        return {**self.ecu.status(), "PlantDataInvalid": float(not self.usable),
                "DbcMismatch": float(self.mismatch)}

    def summary(self) -> dict[str, object]:
        return {"usable": self.usable, "safe_entries": self.safe_entries,
                "resyncs": dict(self.resyncs), "dbc_mismatch": self.mismatch}
