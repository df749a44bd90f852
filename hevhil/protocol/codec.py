"""Encode and decode the DBC's frames with their E2E protection (AUTOSAR profile 2).

`Encoder` owns one message's alive counter: it saturates values to the DBC range (counted),
adds the counter and the lockstep Step, then the profile-2 CRC.
NaN or infinity is never put on the bus: `encode` raises `EncodeError` naming the message and
signal. A non-finite value is a model or controller bug; substituting a number would actuate
something nobody computed, while stopping lets the peer's timeout take it to its safe state.

`Decoder` accepts only the messages its node receives, checks each frame (kind, DLC, CRC,
counter, raw range, value table) and keeps the last valid values per message. A bad frame is
counted and ignored; nothing in `decode` raises on bus input.

Speed (both sit in every control step): the E2E CRC is a table-driven CRC-8 (poly 0x2F,
init and final XOR 0xFF: AUTOSAR profile 2), bit-for-bit what `cantools.autosar` computes
through crccheck, which loops bit by bit in Python and was the largest item of the codec's
profile; tests/bus/test_fast_codec.py checks it on random payloads for every message and
every data ID. The bit packing is `hevhil.protocol.packing`: per message a pack and an unpack
generated from the DBC's layout and compiled once, which give cantools' bytes and raw counts
bit for bit (tests/protocol/test_packing.py: cantools' `encode(strict=False)`, as this codec
used before, and `decode`, on random values for every message). strict=False was right
because `_value` has already enforced presence, finiteness and the DBC range (the only
things strict checks); the generated pack checks only that each raw count fits its bits.
cantools stays the reference in the tests and for the tools that print decoded logs.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from typing import cast

import can
from cantools.database.can import Message, Signal

from hevhil.errors import HevhilError
from hevhil.protocol.dbc import COUNTER, PROTOCOL_SIGNALS, STEP, Dbc
from hevhil.protocol.layout import MessageLayout
from hevhil.protocol.packing import packer
from hevhil.protocol.receiver import MessageState


def _crc8_table(poly: int = 0x2F) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC8_TABLE = _crc8_table()


def profile2_crc(payload: bytes | bytearray, data_id: int) -> int:
    """AUTOSAR E2E profile 2 CRC of bytes 1.. of `payload` followed by `data_id`
    (equal to `cantools.autosar.compute_profile2_crc` for payloads of 2 bytes or more)."""
    table, crc = _CRC8_TABLE, 0xFF
    for byte in payload[1:]:
        crc = table[crc ^ byte]
    return table[crc ^ data_id] ^ 0xFF


class EncodeError(HevhilError, ValueError):
    """A value cannot be encoded (missing signal, NaN or infinity)."""


class Encoder:
    """Builds one message's frames; `saturated` counts values clamped to the DBC range."""

    def __init__(self, dbc: Dbc, message_name: str) -> None:
        self.message: Message = dbc.message(message_name)
        self.data_id = dbc.data_id[message_name]
        self.counter = 0
        self.saturated: Counter[str] = Counter()
        self._has_step = dbc.has_step(message_name)
        self._counter_modulo, self._step_modulo = dbc.counter_modulo, dbc.step_modulo
        app = dbc.app_signals(message_name)
        self._app_signals = [s for s in self.message.signals if s.name in app]
        layout = dbc.layout(message_name)
        self._range = {s.name: (s.minimum, s.maximum) for s in layout.signals}
        self._pack = packer(layout).pack
        # The packer takes every signal in DBC order: where the application's values and the
        # protocol's (counter, Step; the CRC is 0 until computed over the packed bytes) go.
        names = [s.name for s in layout.signals]
        self._app_at = [(names.index(s.name), s) for s in self._app_signals]
        self._counter_at = names.index(COUNTER)
        self._step_at = names.index(STEP) if self._has_step else None
        self._blank_row: list[float] = [0] * len(names)

    @property
    def signal_names(self) -> list[str]:
        """The application signals `encode` expects (protocol signals are added here)."""
        return [s.name for s in self._app_signals]

    def encode(self, signals: Mapping[str, float], step: int | None = None) -> can.Message:
        """The next frame of this message carrying `signals` (physical values)."""
        row = self._blank_row.copy()
        for at, signal in self._app_at:
            row[at] = self._value(signal, signals)
        row[self._counter_at] = self.counter
        if self._step_at is not None:
            if step is None:
                raise EncodeError(f'message "{self.message.name}" needs a Step, got None')
            row[self._step_at] = step % self._step_modulo
        data = bytearray(self._pack(*row))  # in range: checked in _value
        data[0] = profile2_crc(data, self.data_id)
        self.counter = (self.counter + 1) % self._counter_modulo
        return can.Message(arbitration_id=self.message.frame_id, data=data,
                           is_extended_id=False, dlc=self.message.length)

    def _value(self, signal: Signal, signals: Mapping[str, float]) -> float:
        name = self.message.name
        if signal.name not in signals:
            raise EncodeError(f'message "{name}" needs signal "{signal.name}", '
                              f"got only {sorted(signals)}")
        value = float(signals[signal.name])
        if not math.isfinite(value):
            raise EncodeError(f'Expected signal "{signal.name}" in message "{name}" to be '
                              f"finite, but got {value}.")
        low, high = self._range[signal.name]
        if not low <= value <= high:
            self.saturated[signal.name] += 1
            value = min(max(value, low), high)
        return value


class Decoder:
    """The one frame pipeline: every frame a node or a tool judges goes through `decode`.

    `node` names the receiver: it accepts the messages the DBC has it receive and counts its
    own as "own_frame". Without a node (the monitor, a log being read) every DBC message is
    accepted. Either way each frame gets the same checks and per-message state."""

    def __init__(self, dbc: Dbc, node: str | None = None, start_ns: int = 0) -> None:
        self.node = node
        self.ignored: Counter[str] = Counter()
        received = dbc.db.messages if node is None else dbc.received_by(node)
        self._own = set() if node is None else {m.frame_id for m in dbc.sent_by(node)}
        self._messages = {m.frame_id: m for m in received}
        self._data_id = {m.frame_id: dbc.data_id[m.name] for m in self._messages.values()}
        self.states = {m.name: MessageState(m.name, dbc.cycle_ns(m.name), dbc.counter_modulo,
                                            start_ns)
                       for m in self._messages.values()}
        self.last: dict[str, dict[str, float]] = {}
        # Per-message signal facts hoisted out of the per-frame checks (same arithmetic).
        self._checks = {m.name: _signal_checks(m, dbc.layout(m.name))
                        for m in self._messages.values()}
        self._unpack_raw = {m.frame_id: packer(dbc.layout(m.name)).unpack_raw
                            for m in self._messages.values()}
        self._counter_at = {m.name: [s.name for s in m.signals].index(COUNTER)
                            for m in self._messages.values()}

    @property
    def receive_ids(self) -> list[int]:
        """Frame IDs this node listens to (for the bus filters)."""
        return sorted(self._messages)

    def decode(self, msg: can.Message, now_ns: int) -> dict[str, float] | None:
        """Physical values of a frame that passes every check, else None (counted)."""
        message = self._message_for(msg)
        if message is None:
            return None
        state = self.states[message.name]
        data = bytes(msg.data)
        if len(data) != message.length or msg.dlc != message.length:
            state.on_reject("dlc", now_ns)
            return None
        if len(data) < 2 or data[0] != profile2_crc(data, self._data_id[msg.arbitration_id]):
            state.on_reject("crc", now_ns)
            return None
        raw = self._unpack_raw[msg.arbitration_id](data)
        values, problem = _checked_physical(self._checks[message.name], raw)
        if problem is not None:
            state.on_reject(problem, now_ns)
            return None
        if not state.on_frame(raw[self._counter_at[message.name]], now_ns).used:
            return None
        self.last[message.name] = values
        return values

    def valid(self, name: str, now_ns: int) -> bool:
        return self.states[name].valid(now_ns)

    def summary(self, now_ns: int) -> dict[str, object]:
        """Per-message state and the ignored-frame counters (JSON-friendly)."""
        return {"ignored": dict(sorted(self.ignored.items())),
                "messages": {name: s.summary(now_ns) for name, s in self.states.items()}}

    def _message_for(self, msg: can.Message) -> Message | None:
        """The DBC message this frame is, or None with the reason counted."""
        if msg.is_error_frame:
            kind = "error_frame"
        elif msg.is_remote_frame:
            kind = "remote_frame"
        elif msg.is_extended_id:
            kind = "extended_id"  # even with a known number: the DBC's frames are 11-bit
        elif msg.arbitration_id in self._own:
            kind = "own_frame"
        elif msg.arbitration_id not in self._messages:
            kind = "unknown_id"
        else:
            return self._messages[msg.arbitration_id]
        self.ignored[kind] += 1
        return None


_Check = tuple[str, frozenset[int] | None, float, float, float, float]


def signal_values(message: Message, data: bytes, scaling: bool = True) -> dict[str, float]:
    """cantools' decode of a payload, numbers only (value-table entries as their number);
    no check at all: for a frame being changed on purpose (fault injection)."""
    decoded = message.decode(data, decode_choices=False, scaling=scaling)
    # numbers, with decode_choices off, for a message without multiplexing (none in the DBC)
    return cast(dict[str, float], decoded)


def _signal_checks(message: Message, layout: MessageLayout) -> list[_Check]:
    """(name, value table or None, scale, offset, low, high) per signal: a range end plus half
    a raw step still rounds to the end, so it is in range. Scale and offset are cantools'
    own (an integer scale keeps integer values integers)."""
    checks: list[_Check] = []
    for signal, laid in zip(message.signals, layout.signals, strict=True):
        table = laid.choices if signal.name not in PROTOCOL_SIGNALS else None
        half_step = abs(laid.scale) / 2
        checks.append((signal.name, table, signal.scale, signal.offset,
                       laid.minimum - half_step, laid.maximum + half_step))
    return checks


def _checked_physical(checks: list[_Check], raw: tuple[int, ...]
                      ) -> tuple[dict[str, float], str | None]:
    """Physical values, or the first problem ('value_table', 'range'), in one pass (raw: the
    packer's counts in DBC order, as cantools' decode with scaling=False gives them). An
    integer scale keeps an int."""
    values: dict[str, float] = {}
    for (name, table, scale, offset, low, high), value in zip(checks, raw, strict=True):
        if table is not None and value not in table:
            return values, "value_table"
        physical = value * scale + offset
        physical = int(physical) if isinstance(physical, int) else float(physical)
        if not low <= physical <= high:
            return values, "range"
        values[name] = physical
    return values, None


def roundtrip(encoder: Encoder, decoder: Decoder, signals: Mapping[str, float],
              now_ns: int, step: int | None = None) -> dict[str, float] | None:
    """What the receiver sees of `signals`: the same quantisation, E2E and checks as the bus."""
    return decoder.decode(encoder.encode(signals, step), now_ns)
