"""The plant's safe state: what it actuates when the ECU's commands are not valid.

`CommandGuard.step(...)` is pure and clock-free (the node passes its receiver time in ns):

- NORMAL: a valid ECU_Command younger than the hold time is actuated as it is.
- HOLD: the command is not valid (a WRONGSEQUENCE not yet recovered, a gap) but the last valid
  frame is younger than `hold_ns` (the receiver's timeout, 3 cycles of ECU_Command): the last
  valid command is held, as a real actuator ECU would ride through a short gap.
- SAFE: older than that, or the DBC identity check failed (refuse at once, no hold): engine and
  motor torque ramp to zero at `ramp_nm_per_s`, the clutch is opened (clamp force 0 at once; the
  plant's actuator lag still applies), no starter, ignition kept as last commanded so a running
  engine idles down instead of stalling under load, DriveMode SAFE.
- NONE: no valid command ever (start-up): the safe command itself (zero torque, clutch open).

The safe command (every ECU_Command signal at zero but DriveMode, which is the DBC's SAFE) is
built by the node from the DBC (`hevhil.runtime.nodes.safe_command`).

CommandTimeout (PLANT_Status) is set in HOLD, SAFE and NONE. SAFE is left only for a valid
command: frames that arrive while the receiver recovers (3 good frames) keep it SAFE rather
than bring back the command held from before the outage. When valid commands return the
guard goes back to NORMAL at once: the ECU re-synchronises and its commands start from its own
safe values, so there is no step to smooth here. Each entry into SAFE is booked with the time
since the last valid frame, which the node reports (`latencies_ms`).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping

DEFAULT_RAMP_NM_PER_S = 2000.0  # 2 Nm per 1 ms step: 850 Nm to zero in 0.43 s
TORQUES = ("EngineTorqueReq", "MotorTorqueReq")  # ramped down, not cut
KEPT = ("IgnitionReq",)  # as last commanded: a running engine idles down instead of stalling


class GuardState(enum.Enum):
    NONE = "none"
    NORMAL = "normal"
    HOLD = "hold"
    SAFE = "safe"


class CommandGuard:
    """Chooses the command the plant actuates; `state`, `timeout_flag` and counters for status."""

    def __init__(self, hold_ns: int, safe: Mapping[str, float],
                 ramp_nm_per_s: float = DEFAULT_RAMP_NM_PER_S) -> None:
        if hold_ns <= 0 or ramp_nm_per_s <= 0:
            raise ValueError(f"hold_ns and ramp_nm_per_s must be positive, got "
                             f"{hold_ns!r}, {ramp_nm_per_s!r}")
        self.hold_ns = hold_ns
        self.safe = dict(safe)
        self.ramp_nm_per_s = ramp_nm_per_s
        self.state = GuardState.NONE
        self.latencies_ns: list[int] = []  # last valid frame -> SAFE, per entry
        self.resumed = 0
        self.safe_ns = 0  # time spent in SAFE
        self._held: dict[str, float] | None = None
        self._out: dict[str, float] = dict(self.safe)
        self._last_now: int | None = None

    @property
    def timeout_flag(self) -> bool:
        return self.state is not GuardState.NORMAL

    def step(self, command: Mapping[str, float] | None, valid: bool, last_good_ns: int | None,
             now_ns: int, dt_s: float, refuse: bool = False) -> dict[str, float]:
        """The command to actuate for the next `dt_s` seconds, at receiver time `now_ns`."""
        if self.state is GuardState.SAFE and self._last_now is not None:
            self.safe_ns += now_ns - self._last_now
        self._last_now = now_ns
        age = None if last_good_ns is None else now_ns - last_good_ns
        fresh = valid and age is not None and age < self.hold_ns
        if fresh and command is not None and not refuse:
            self._enter(GuardState.NORMAL, age)
            self._held = dict(command)
            self._out = dict(command)
        elif self._held is None and not refuse:
            self._enter(GuardState.NONE, age)
            self._out = dict(self.safe)
        elif not refuse and self._held is not None and age is not None and age < self.hold_ns \
                and self.state is not GuardState.SAFE:
            self._enter(GuardState.HOLD, age)
            self._out = dict(self._held)
        else:
            self._enter(GuardState.SAFE, age)
            self._out = self._ramp_down(dt_s)
        return dict(self._out)

    def summary(self) -> dict[str, object]:
        """JSON-friendly: state, entries into SAFE and their latency, resumptions."""
        lat = [n / 1e6 for n in self.latencies_ns]
        return {"state": self.state.value, "safe_entries": len(lat), "latencies_ms": lat,
                "max_latency_ms": max(lat, default=None), "resumed": self.resumed,
                "safe_s": self.safe_ns / 1e9, "ramp_nm_per_s": self.ramp_nm_per_s,
                "hold_ms": self.hold_ns / 1e6}

    def _enter(self, state: GuardState, age: int | None) -> None:
        if state is self.state:
            return
        if state is GuardState.SAFE:
            self.latencies_ns.append(age if age is not None else 0)
        if state is GuardState.NORMAL and self.state is not GuardState.NONE:
            self.resumed += 1
        self.state = state

    def _ramp_down(self, dt_s: float) -> dict[str, float]:
        out = dict(self._out)
        step = self.ramp_nm_per_s * dt_s
        for name in TORQUES:
            value = float(out.get(name, 0.0))
            out[name] = max(0.0, value - step) if value > 0 else min(0.0, value + step)
        out.update({k: v for k, v in self.safe.items() if k not in TORQUES and k not in KEPT})
        for name in KEPT:
            out.setdefault(name, self.safe[name])
        return out
