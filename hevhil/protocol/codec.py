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
used before, and `decode`, on random values for every message). The checks around them are
generated from the same plan (`hevhil.protocol.checked`), in place of a Python loop over the
signals every frame: per message one `encode` (presence, finiteness and saturation to the DBC
range, the only things cantools' strict checks, then the pack, which checks only that each
raw count fits its bits) and one `check` (value tables, scaling, range), compiled once; the
messages of `EncodeError` and the saturation counts stay here.
cantools stays the reference in the tests and for the tools that print decoded logs.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from typing import cast

import can
from cantools.database.can import Message

from hevhil.errors import HevhilError
from hevhil.protocol.checked import CheckFunction, check_function, encode_function
from hevhil.protocol.dbc import Dbc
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
        self._counter_modulo = dbc.counter_modulo
        self._frame_id, self._length = self.message.frame_id, self.message.length
        self._app_names = dbc.app_signals(message_name)
        # checks, saturation and packing in one function generated from the packing plan
        self._values = encode_function(packer(dbc.layout(message_name)).plan, dbc.step_modulo,
                                       self._saturate, self._missing, self._no_step)

    @property
    def signal_names(self) -> list[str]:
        """The application signals `encode` expects (protocol signals are added here)."""
        return list(self._app_names)

    def encode(self, signals: Mapping[str, float], step: int | None = None) -> can.Message:
        """The next frame of this message carrying `signals` (physical values)."""
        data = bytearray(self._values(signals, self.counter, step))
        data[0] = profile2_crc(data, self.data_id)
        self.counter = (self.counter + 1) % self._counter_modulo
        return can.Message(arbitration_id=self._frame_id, data=data, is_extended_id=False,
                           dlc=self._length)

    def _saturate(self, name: str, value: float, low: float, high: float) -> float:
        """A value outside the DBC range: refused if not finite, else counted and clamped."""
        if not math.isfinite(value):
            raise EncodeError(f'Expected signal "{name}" in message "{self.message.name}" to '
                              f"be finite, but got {value}.")
        self.saturated[name] += 1
        return min(max(value, low), high)

    def _missing(self, signals: Mapping[str, float]) -> EncodeError:
        """The error for the first application signal (DBC order) that `signals` lacks."""
        name = next(name for name in self._app_names if name not in signals)
        return EncodeError(f'message "{self.message.name}" needs signal "{name}", '
                           f"got only {sorted(signals)}")

    def _no_step(self) -> EncodeError:
        return EncodeError(f'message "{self.message.name}" needs a Step, got None')


@dataclass(frozen=True, slots=True)
class _Received:
    """What `decode` needs of one received message, found by frame ID once per frame."""

    name: str
    length: int
    data_id: int
    state: MessageState
    check: CheckFunction  # generated: unpack, value tables, scaling, ranges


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
        self.states = {m.name: MessageState(m.name, dbc.cycle_ns(m.name), dbc.counter_modulo,
                                            start_ns)
                       for m in received}
        self.last: dict[str, dict[str, float]] = {}
        self._received = {m.frame_id: _Received(m.name, m.length, dbc.data_id[m.name],
                                                self.states[m.name],
                                                check_function(packer(dbc.layout(m.name)).plan))
                          for m in received}

    @property
    def receive_ids(self) -> list[int]:
        """Frame IDs this node listens to (for the bus filters)."""
        return sorted(self._received)

    def decode(self, msg: can.Message, now_ns: int) -> dict[str, float] | None:
        """Physical values of a frame that passes every check, else None (counted)."""
        message = self._message_for(msg)
        if message is None:
            return None
        state = message.state
        data = bytes(msg.data)
        if len(data) != message.length or msg.dlc != message.length:
            state.on_reject("dlc", now_ns)
            return None
        if len(data) < 2 or data[0] != profile2_crc(data, message.data_id):
            state.on_reject("crc", now_ns)
            return None
        checked = message.check(data)
        if isinstance(checked, str):  # the first value-table or range problem
            state.on_reject(checked, now_ns)
            return None
        values, counter = checked
        if not state.on_frame(counter, now_ns).used:
            return None
        self.last[message.name] = values
        return values

    def valid(self, name: str, now_ns: int) -> bool:
        return self.states[name].valid(now_ns)

    def summary(self, now_ns: int) -> dict[str, object]:
        """Per-message state and the ignored-frame counters (JSON-friendly)."""
        return {"ignored": dict(sorted(self.ignored.items())),
                "messages": {name: s.summary(now_ns) for name, s in self.states.items()}}

    def _message_for(self, msg: can.Message) -> _Received | None:
        """The DBC message this frame is, or None with the reason counted."""
        if msg.is_error_frame:
            kind = "error_frame"
        elif msg.is_remote_frame:
            kind = "remote_frame"
        elif msg.is_extended_id:
            kind = "extended_id"  # even with a known number: the DBC's frames are 11-bit
        elif msg.arbitration_id in self._own:
            kind = "own_frame"
        elif msg.arbitration_id not in self._received:
            kind = "unknown_id"
        else:
            return self._received[msg.arbitration_id]
        self.ignored[kind] += 1
        return None


def signal_values(message: Message, data: bytes, scaling: bool = True) -> dict[str, float]:
    """cantools' decode of a payload, numbers only (value-table entries as their number);
    no check at all: for a frame being changed on purpose (fault injection)."""
    decoded = message.decode(data, decode_choices=False, scaling=scaling)
    # numbers, with decode_choices off, for a message without multiplexing (none in the DBC)
    return cast(dict[str, float], decoded)


def roundtrip(encoder: Encoder, decoder: Decoder, signals: Mapping[str, float],
              now_ns: int, step: int | None = None) -> dict[str, float] | None:
    """What the receiver sees of `signals`: the same quantisation, E2E and checks as the bus."""
    return decoder.decode(encoder.encode(signals, step), now_ns)
