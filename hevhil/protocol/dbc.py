"""Load the DBC, the only contract between the nodes, into the protocol both nodes speak.

`load_dbc()` returns a `Dbc`: the cantools database plus every protocol fact the nodes, the
in-process link and the tools use, read from the file and nowhere restated:

- the identity hash and the protocol version (VERSION) a node sends in its heartbeat;
- per message its cycle time (`GenMsgCycleTime`), E2E data ID, sender and receivers, its
  application signals (all but CRC, AliveCounter and Step) and its bit layout
  (`hevhil.protocol.layout`: start, length, byte order, signedness, scale, offset, range, raw
  counts);
- the alive-counter and Step moduli, from those signals' lengths;
- the value tables as enums (DriveMode, ClutchState, Case) and the cases the ECU can run
  (the Case table's labels inside the signal's range); the tables the code switches on
  (`hevhil.protocol.tables`: DriveMode, ClutchState) must be the DBC's, or it is refused;
- the control period: the cycle time of the messages both nodes send every control step.
  A DBC where those differ, or where a slower message is not a whole number of control
  steps, is refused: the loops run at the DBC's period, but at one period.

Anything missing or inconsistent is a one-line `DbcError` naming the file and the message,
before a bus opens.
"""

from __future__ import annotations

import enum
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path

import cantools
from cantools.database.can import Message

from hevhil.config.paths import default_dbc_path
from hevhil.errors import DbcError
from hevhil.protocol.layout import MessageLayout, message_layout, value_table
from hevhil.protocol.tables import TYPED_TABLES

CRC, COUNTER, STEP = "CRC", "AliveCounter", "Step"
E2E_SIGNALS = (CRC, COUNTER)  # the profile-2 layout every frame must carry
PROTOCOL_SIGNALS = frozenset({CRC, COUNTER, STEP})  # filled in by the codec, not the nodes
REQUIRED_ATTRIBUTES = ("GenMsgCycleTime", "E2EDataID")
# What the nodes send every control step (the plant its torques and speeds, the ECU the
# command answering them): one cycle time between them, the control period.
CONTROL_MESSAGES = ("PLANT_Torques", "PLANT_Speeds", "ECU_Command")
CASE_SIGNAL = "Case"
NS_PER_MS = 1_000_000


@dataclass(frozen=True)
class Dbc:
    """A checked DBC: the database and the per-message facts the nodes use."""

    db: cantools.database.can.Database
    path: Path
    hash32: int
    cycle_ms: dict[str, int] = field(repr=False)
    data_id: dict[str, int] = field(repr=False)
    protocol_version: int  # the number ending the DBC's VERSION line ("hevhil 1")
    layouts: dict[str, MessageLayout] = field(repr=False)
    enums: dict[str, type[enum.IntEnum]] = field(repr=False)
    counter_modulo: int
    step_modulo: int
    control_period_ns: int

    @property
    def nodes(self) -> tuple[str, ...]:
        return tuple(node.name for node in self.db.nodes)

    def message(self, name: str) -> Message:
        """The message called `name`; an unknown name lists the valid ones."""
        try:
            return self.db.get_message_by_name(name)
        except KeyError:
            names = ", ".join(m.name for m in self.db.messages)
            raise DbcError(f'{self.path}: no message "{name}" (expected one of {names})') from None

    def cycle_ns(self, name: str) -> int:
        return self.cycle_ms[name] * NS_PER_MS

    def control_steps(self, name: str) -> int:
        """`name`'s cycle time in control steps (a whole number: checked at load)."""
        return self.cycle_ns(name) // self.control_period_ns

    def layout(self, name: str) -> MessageLayout:
        return self.layouts[self.message(name).name]

    def app_signals(self, name: str) -> tuple[str, ...]:
        """The signals a node fills in (the codec adds CRC, AliveCounter and Step)."""
        return tuple(s.name for s in self.layout(name).signals if s.name not in PROTOCOL_SIGNALS)

    def has_step(self, name: str) -> bool:
        return any(s.name == STEP for s in self.layout(name).signals)

    def enum(self, signal: str) -> type[enum.IntEnum]:
        """The value table of `signal` as an IntEnum; an unknown name lists the valid ones."""
        try:
            return self.enums[signal]
        except KeyError:
            raise DbcError(f'{self.path}: no value table for signal "{signal}" (expected one '
                           f"of {', '.join(sorted(self.enums))})") from None

    def check_table(self, signal: str, expected: type[IntEnum]) -> None:
        """Refuse, in one line, a DBC whose `signal` values (`labels`) are not `expected` (the
        typed enum the code switches on, `hevhil.protocol.tables`)."""
        table = self.labels(signal)
        ours = {member.name: int(member.value) for member in expected}
        if table != ours:
            raise DbcError(f'{self.path}: signal "{signal}": value table {_listed(table)}, but '
                           f"{expected.__module__}.{expected.__qualname__} is {_listed(ours)}")

    def code(self, signal: str, label: str) -> int:
        """The number of `label` in `signal`'s value table (e.g. DriveMode SAFE -> 6)."""
        table = self.enum(signal)
        try:
            return int(table[label])
        except KeyError:
            raise DbcError(f'{self.path}: signal "{signal}" has no value "{label}" (expected '
                           f"one of {', '.join(table.__members__)})") from None

    def labels(self, signal: str) -> dict[str, int]:
        """`signal`'s value table inside the signal's range (a RESERVED code beyond it is no
        value the signal can take)."""
        layout = next(s for m in self.layouts.values() for s in m.signals if s.name == signal)
        return {member.name: int(member.value) for member in self.enum(signal)
                if layout.minimum <= member.value <= layout.maximum}

    @property
    def cases(self) -> tuple[str, ...]:
        """The controller cases: the Case value table's labels inside the signal's range."""
        return tuple(self.labels(CASE_SIGNAL))

    def case_code(self, case: str) -> int:
        """The Case number of a case label; an unknown label lists the valid ones."""
        if case not in self.cases:
            raise DbcError(f"{self.path}: --case: expected one of the Case value table's "
                           f"{', '.join(map(repr, self.cases))}, got {case!r}")
        return self.code(CASE_SIGNAL, case)

    def sent_by(self, node: str) -> tuple[Message, ...]:
        """Messages whose DBC sender is `node`."""
        self._check_node(node)
        return tuple(m for m in self.db.messages if node in m.senders)

    def received_by(self, node: str) -> tuple[Message, ...]:
        """Messages with at least one signal that `node` receives."""
        self._check_node(node)
        return tuple(m for m in self.db.messages
                     if any(node in s.receivers for s in m.signals))

    def _check_node(self, node: str) -> None:
        if node not in self.nodes:
            raise DbcError(f"{self.path}: unknown node {node!r} "
                           f"(expected one of {', '.join(self.nodes)})")


def _listed(table: Mapping[str, int]) -> str:
    """A value table as the DBC writes it: '0 "EV" 1 "ENGINE_START" ...'."""
    return " ".join(f'{value} "{name}"' for name, value in sorted(table.items(),
                                                                  key=lambda item: item[1]))


def load_dbc(path: Path | str | None = None) -> Dbc:
    """Read and check the DBC at `path` (default: the project's own)."""
    path = Path(path) if path is not None else default_dbc_path()
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DbcError(f"{path}: cannot read DBC: {exc.strerror or exc}") from None
    try:
        db = cantools.database.load_string(raw.decode("utf-8"), database_format="dbc",
                                           strict=True)
    except (UnicodeDecodeError, cantools.database.UnsupportedDatabaseFormatError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DbcError(f"{path}: not a valid DBC: {first}") from None
    if not isinstance(db, cantools.database.can.Database) or not db.messages:
        raise DbcError(f"{path}: the DBC defines no messages")
    cycle_ms: dict[str, int] = {}
    data_id: dict[str, int] = {}
    for message in db.messages:
        cycle_ms[message.name], data_id[message.name] = _check_message(path, message)
    # The hash covers the bytes on disk, so two nodes agree only on the very same file.
    hash32 = int.from_bytes(hashlib.sha256(raw).digest()[:4], "big")
    dbc = Dbc(db, path, hash32, cycle_ms, data_id, protocol_version=_version(path, db.version),
              layouts={m.name: message_layout(m) for m in db.messages},
              enums=_value_tables(path, db.messages),
              counter_modulo=_modulo(path, db.messages, COUNTER),
              step_modulo=_modulo(path, db.messages, STEP),
              control_period_ns=_control_period_ms(path, db, cycle_ms) * NS_PER_MS)
    for signal, typed in TYPED_TABLES.items():
        dbc.check_table(signal, typed)
    return dbc


def _version(path: Path, version: str | None) -> int:
    """The protocol version the heartbeats carry: the number ending the DBC's VERSION."""
    words = (version or "").split()
    if not words or not words[-1].isdigit():
        raise DbcError(f'{path}: VERSION "{version or ""}": expected a name and a number '
                       '(e.g. "hevhil 1"), the protocol version the heartbeats carry')
    return int(words[-1])


def _modulo(path: Path, messages: list[Message], name: str) -> int:
    """2**length of the signal `name`, the same in every message that carries it."""
    lengths = {m.name: s.length for m in messages for s in m.signals if s.name == name}
    if not lengths:
        raise DbcError(f'{path}: no message carries the signal "{name}"')
    first, length = next(iter(lengths.items()))
    for message, other in lengths.items():
        if other != length:
            raise DbcError(f'{path}: message "{message}": signal "{name}" has {other} bits, '
                           f'but in "{first}" it has {length}: one counter for every frame')
    return 1 << length


def _value_tables(path: Path, messages: list[Message]) -> dict[str, type[enum.IntEnum]]:
    """Every application signal's value table as an enum, keyed by signal name."""
    tables: dict[str, type[enum.IntEnum]] = {}
    for message in messages:
        for signal in message.signals:
            if not signal.choices or signal.name in PROTOCOL_SIGNALS:
                continue
            table = value_table(signal)
            known = tables.setdefault(signal.name, table)
            if dict(known.__members__) != dict(table.__members__):
                raise DbcError(f'{path}: message "{message.name}": signal "{signal.name}" has '
                               "another value table than the signal of that name elsewhere")
    if CASE_SIGNAL not in tables:
        raise DbcError(f'{path}: no value table for the signal "{CASE_SIGNAL}" (the cases)')
    return tables


def _control_period_ms(path: Path, db: cantools.database.can.Database,
                       cycle_ms: Mapping[str, int]) -> int:
    """The one cycle time of CONTROL_MESSAGES; every other message a whole number of it."""
    names = {m.name for m in db.messages}
    missing = [name for name in CONTROL_MESSAGES if name not in names]
    if missing:
        raise DbcError(f'{path}: no message "{missing[0]}" (the nodes send '
                       f"{', '.join(CONTROL_MESSAGES)} every control step)")
    first = CONTROL_MESSAGES[1]  # PLANT_Speeds carries the control step's number
    period = cycle_ms[first]
    for name in CONTROL_MESSAGES:
        if cycle_ms[name] != period:
            raise DbcError(f'{path}: message "{name}": GenMsgCycleTime {cycle_ms[name]} ms, but '
                           f"{first} has {period} ms: the messages sent every control step "
                           f"({', '.join(CONTROL_MESSAGES)}) share one cycle time")
    for name, cycle in cycle_ms.items():
        if cycle % period:
            raise DbcError(f'{path}: message "{name}": GenMsgCycleTime {cycle} ms is not a '
                           f"whole number of control steps ({first}: {period} ms)")
    return period


def _check_message(path: Path, message: Message) -> tuple[int, int]:
    """(cycle time ms, E2E data ID) of one message, or a DbcError saying what is missing."""
    where = f'{path}: message "{message.name}"'
    if message.is_extended_frame or message.is_fd:
        raise DbcError(f"{where}: expected a classical frame with an 11-bit ID")
    for signal in message.signals:
        if signal.minimum is None or signal.maximum is None:
            raise DbcError(f'{where}: signal "{signal.name}" has no [min|max] range')
    names = {signal.name for signal in message.signals}
    for name in E2E_SIGNALS:
        if name not in names:
            raise DbcError(f'{where}: missing the E2E signal "{name}"')
    attributes = message.dbc.attributes if message.dbc is not None else {}
    for attribute in REQUIRED_ATTRIBUTES:
        if attribute not in attributes:
            raise DbcError(f'{where}: missing the attribute "{attribute}"')
    cycle, ident = int(attributes["GenMsgCycleTime"].value), int(attributes["E2EDataID"].value)
    if cycle <= 0:
        raise DbcError(f"{where}: GenMsgCycleTime must be positive, got {cycle}")
    if not 0 <= ident <= 255:
        raise DbcError(f"{where}: E2EDataID must be 0..255 for profile 2, got {ident}")
    if len(message.senders) != 1:
        raise DbcError(f"{where}: expected exactly one sender, got {message.senders}")
    return cycle, ident
