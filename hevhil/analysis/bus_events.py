"""What a listener on the bus can tell of the nodes' events: the same stream, from frames alone.

`hevhil monitor`, `hevhil dump` and the dashboard see only the bus. They cannot know a node's
causes, but the nodes put their states on it, and the frames themselves show the rest.
`BusEvents` follows the frames a listener judges with the nodes' own pipeline (its `Decoder`,
without a node) and emits, on an `Events` stream of the same Event type (node "bus"):

- a node's safe state as its frames carry it: PLANT_Status.CommandTimeout (the plant holds or
  ramps down) and ECU_Command's DriveMode SAFE (the ECU's safe command), set and cleared; a
  node's DbcMismatch flag; the two heartbeats' DbcHash against this DBC;
- a message that stops and comes back, a node's heartbeat that stops (the node lost) and
  comes back (`ReceiveWatch`, as the nodes use it);
- bursts of rejected frames, per message and for frames that are no DBC message at all.

No new signal is put on the bus for this: the status frames' flags already carry the safe
states the nodes enter, the cause of each is in the node's own console and summary, and the
0.9 % of bus load left by the DBC's 40 % budget would be spent on a copy of what is there.
Times: the frames' (wall clock); `sim_time` is the run's time where the listener knows it
(the dashboard's timeline), else None.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from hevhil.protocol.codec import Decoder
from hevhil.protocol.dbc import Dbc
from hevhil.runtime.events import Events, Kind
from hevhil.runtime.watch import ReceiveWatch

NODES = (("PLANT", "PLANT_Heartbeat"), ("ECU", "ECU_Heartbeat"))


@dataclass(frozen=True)
class Flag:
    """A signal whose change is an event: raised (`on`), cleared."""

    subject: str
    raised: Kind
    cleared: Kind
    on: str
    off: str
    condition: str


FLAGS = {
    ("PLANT_Status", "CommandTimeout"): Flag(
        "PLANT", Kind.SAFE_STATE, Kind.SAFE_STATE_LEFT,
        "CommandTimeout set (PLANT_Status): it holds the last command or ramps down",
        "CommandTimeout cleared (PLANT_Status): it actuates the ECU's commands", "safe_state"),
    ("PLANT_Status", "DbcMismatch"): Flag(
        "PLANT", Kind.DBC_MISMATCH, Kind.DBC_CONFIRMED,
        "DbcMismatch set (PLANT_Status): it refuses the ECU's commands",
        "DbcMismatch cleared (PLANT_Status)", "dbc_mismatch"),
    ("ECU_Status", "DbcMismatch"): Flag(
        "ECU", Kind.DBC_MISMATCH, Kind.DBC_CONFIRMED,
        "DbcMismatch set (ECU_Status): it sends its safe command",
        "DbcMismatch cleared (ECU_Status)", "dbc_mismatch"),
}
SAFE_MODE = Flag("ECU", Kind.SAFE_STATE, Kind.SAFE_STATE_LEFT,
                 "DriveMode SAFE (ECU_Command): zero torque, clutch open",
                 "DriveMode {mode} (ECU_Command): out of its safe state", "safe_state")


class BusEvents:
    """Events from what a listener's `decoder` judges: `frame` per decoded frame, `poll`
    once in a while (a redraw)."""

    def __init__(self, dbc: Dbc, decoder: Decoder, events: Events,
                 sim_time: Callable[[], float | None] = lambda: None) -> None:
        self.dbc, self.events, self.sim_time = dbc, events, sim_time
        self._safe = dbc.code("DriveMode", "SAFE")
        self._modes = dbc.enum("DriveMode")
        self._flags: dict[tuple[str, str], bool] = {}
        self._was_clear: set[tuple[str, str]] = set()
        self._hashes: dict[str, int] = {}
        self.watches: list[ReceiveWatch] = []
        for i, (node, heartbeat) in enumerate(NODES):
            sent = {m.name for m in dbc.sent_by(node)}
            self.watches.append(ReceiveWatch(
                {name: s for name, s in decoder.states.items() if name in sent}, events,
                peer=node, heartbeat=heartbeat, ignored=decoder.ignored if i == 0 else None))

    def frame(self, message: str, values: dict[str, float]) -> None:
        """A frame the pipeline accepted: its flags, its drive mode, its DBC hash."""
        for (name, signal), flag in FLAGS.items():
            if name == message:
                self._flag((name, signal), flag, bool(values[signal]), "")
        if message == "ECU_Command":
            mode = int(values["DriveMode"])
            self._flag(("ECU_Command", "DriveMode"), SAFE_MODE, mode == self._safe,
                       self._modes(mode).name)
        if "DbcHash" in values:
            self._hash(message, int(values["DbcHash"]))

    def poll(self, now_ns: int) -> None:
        """Timeouts, recoveries and bursts of rejected frames up to `now_ns` (wall clock)."""
        for watch in self.watches:
            watch.poll(now_ns, self.sim_time())

    def _flag(self, key: tuple[str, str], flag: Flag, on: bool, mode: str) -> None:
        """Tell a change of the flag; the first value is where the listener came in, and a
        flag cleared that was never clear before is a node starting up, not an event."""
        before = self._flags.get(key)
        self._flags[key] = on
        started = key in self._was_clear
        if not on:
            self._was_clear.add(key)
        if before is None or before == on or (not on and not started):
            return
        text = flag.on if on else flag.off.format(mode=mode)
        self.events.emit(flag.raised if on else flag.cleared, flag.subject, text,
                         t_s=self.sim_time(), conditions=(flag.condition,), failed=on)

    def _hash(self, heartbeat: str, value: int) -> None:
        if self._hashes.get(heartbeat) == value:
            return
        self._hashes[heartbeat] = value
        node = heartbeat.split("_")[0]
        if value != self.dbc.hash32:
            self.events.emit(Kind.DBC_MISMATCH, node,
                             f"{heartbeat} DbcHash {value:08x} is not this DBC's "
                             f"({self.dbc.hash32:08x}): it runs another DBC",
                             t_s=self.sim_time(), conditions=("dbc_mismatch",), failed=True)
