"""The diagnostics as the ECU node runs them: opened at start-up, driven by its control loop.

`open_diagnostics(args, dbc, initial, apply)` resolves the SecurityAccess secret
(`--uds-secret-file`, else HEVHIL_UDS_SECRET, else the bench default, named insecure in one
line), builds the `Diagnostics` bundle and attaches it to a bus handle of its own, filtered to
the diagnostic request IDs. Without can-isotp (the `diag` extra) the node runs without a
server and says so in one line.

`LoopDiagnostics` is what the node's loop calls, all from its one thread:

- `apply_pending()` before a control step: queued calibration writes take effect;
- `after_step(values)` once the step's ECU_Command has left: the live values published, then at
  most one request answered (`Diagnostics.poll`, no wait); True when that request was an
  ECUReset the node must carry out now (rebuild its ECU logic, then `restarted()`);
- `monitor(...)` at ECU_Status's cycle (the DBC's): the receivers' state, the safe state, the
  DBC identity and the overruns to the fault monitors;
- `idle()` while no frame comes: requests still answered.

The node's event stream tells each DTC once: when it is confirmed (its first failure since the
last clear) and when a tester clears it.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Mapping

import can

from ecu_node.diag.calibration import Apply
from ecu_node.diag.diagnostics import Diagnostics, default_serial
from ecu_node.diag.fault_memory import FaultContext, Snapshot
from ecu_node.diag.live import LiveValues
from ecu_node.diag.monitors import MessageHealth
from ecu_node.diag.transport import DiagUnavailable, import_isotp
from hevhil.canio import bus as hbus
from hevhil.protocol.dbc import Dbc
from hevhil.protocol.receiver import MessageState
from hevhil.protocol.uds import dtcs
from hevhil.protocol.uds.catalog import SERVER_RECEIVE_IDS
from hevhil.protocol.uds.security import resolve_secret
from hevhil.runtime.events import Events, Kind

log = logging.getLogger(__name__)
NODE = "ECU"
COUNTER_FAULTS = ("repeated", "wrong_sequence")  # the receiver's counts the counter DTC takes
RESET_NAMES = {0x01: "hard", 0x03: "soft"}


def open_diagnostics(args: argparse.Namespace, dbc: Dbc, initial: Mapping[str, float],
                     apply: Apply) -> tuple[Diagnostics, can.BusABC] | None:
    """The node's diagnostics on a bus handle of their own, or None without can-isotp."""
    secret = resolve_secret(getattr(args, "uds_secret_file", None))
    try:
        import_isotp()
    except DiagUnavailable as exc:
        log.warning("UDS diagnostics off: %s", exc)
        return None
    diag = Diagnostics.create(dbc, default_serial(), secret, initial, apply)
    bus, description = hbus.open_bus(args, SERVER_RECEIVE_IDS)
    diag.attach(bus)
    say = log.warning if secret.insecure else log.info
    say("%s", secret.describe())
    log.info("UDS diagnostics on 0x%03X/0x%03X: %s", *SERVER_RECEIVE_IDS, description)
    return diag, bus


def health(states: Mapping[str, MessageState], now_ns: int) -> dict[str, MessageHealth]:
    """Each received message's state as the fault monitors take it."""
    return {name: MessageHealth(state.timed_out(now_ns), state.counts["timeout"],
                                state.counts["crc"],
                                sum(state.counts[k] for k in COUNTER_FAULTS))
            for name, state in states.items()}


class LoopDiagnostics:
    """The ECU node's side of its `Diagnostics` (see the module docstring)."""

    def __init__(self, diag: Diagnostics, dbc: Dbc, events: Events) -> None:
        self.diag, self.events = diag, events
        self.ids = {m.name: m.frame_id for m in dbc.received_by(NODE)}
        self.dtcs_told = 0
        diag.memory.on_confirmed = self._confirmed
        diag.memory.on_cleared = self._cleared

    def apply_pending(self) -> dict[str, float]:
        return self.diag.calibration.apply_pending()

    def after_step(self, values: LiveValues) -> bool:
        """Publish the step's values and answer at most one request; True: reset now."""
        self.diag.live.publish(values)
        self.diag.poll()
        return self.diag.reset_requested.is_set()

    def idle(self) -> bool:
        """No frame for a while: still answer a request; True: reset now."""
        self.diag.poll()
        return self.diag.reset_requested.is_set()

    @property
    def reset_name(self) -> str:
        reset = self.diag.reset_type
        return RESET_NAMES.get(reset, f"type 0x{reset:02X}") if reset is not None else "?"

    def restarted(self) -> None:
        self.diag.restarted()

    def monitor(self, context: FaultContext, states: Mapping[str, MessageState], now_ns: int,
                safe_state: bool, safe_entries: int, dbc_mismatch: bool | None,
                overruns: int, step: int, invalid_message: str | None) -> None:
        """One run of the fault monitors (at ECU_Status's cycle)."""
        messages = {n: h for n, h in health(states, now_ns).items() if n in self.ids}
        self.diag.monitors.update(context, messages, safe_state, safe_entries, dbc_mismatch,
                                  overruns, step, self.ids.get(invalid_message or ""))

    def _confirmed(self, dtc: dtcs.DtcDef, snapshot: Snapshot) -> None:
        self.dtcs_told += 1
        self.events.emit(Kind.DTC_SET, dtc.text, f"confirmed: {dtc.meaning} ({dtc.name})",
                         "kept in the fault memory with a snapshot (0x19 reads it, 0x14 "
                         "clears it)", dtc=dtc.text, name=dtc.name,
                         vehicle_speed_kmh=round(snapshot.vehicle_speed_kmh, 2))

    def _cleared(self, cleared: list[dtcs.DtcDef]) -> None:
        self.events.emit(Kind.DTC_CLEARED, "fault memory",
                         f"{len(cleared)} DTC{'s' if len(cleared) > 1 else ''} cleared by a "
                         f"tester (0x14): {', '.join(d.text for d in cleared)}",
                         "their status back to not tested since the clear",
                         dtcs=[d.text for d in cleared])

    def summary(self) -> dict[str, object]:
        return {**self.diag.summary(), "dtcs_told": self.dtcs_told,
                "secret": self.diag.secret.source}

