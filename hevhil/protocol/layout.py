"""Where each signal sits in its frame and what its raw counts mean, read once from the DBC.

A `MessageLayout` is a plain, frozen description of one message: per signal the start bit,
length, byte order, signedness, scale, offset (and whether cantools keeps whole numbers whole
or the raw value is an IEEE float), the DBC range and the raw counts of that range (the counts
the encoder saturates to), and the value table if it has one. Everything a bit-level
pack/unpack needs is here as numbers: `hevhil.protocol.packing` generates the codec's from it.

`value_table(signal)` turns a DBC value table into an `IntEnum` named after the signal
(DriveMode, ClutchState, Case), so code that needs a mode's number asks the DBC for it.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import cast

from cantools.database.can import Message, Signal

RAW_TOLERANCE = 1e-6  # of one count: a range end written in decimals (327.67) is a whole count


@dataclass(frozen=True, slots=True)
class SignalLayout:
    """One signal: its bits, its scaling and its range (physical and raw)."""

    name: str
    start: int
    length: int
    little_endian: bool
    signed: bool
    scale: float
    offset: float
    minimum: float
    maximum: float
    raw_low: int  # the raw counts of the range's ends: what the encoder saturates to
    raw_high: int
    choices: frozenset[int] | None  # the value table's numbers, if the signal has one
    integer_scaling: bool  # whole scale and offset on integer counts: cantools keeps ints
    float_raw: bool  # the raw value is an IEEE float (SIG_VALTYPE_), not a count

    @property
    def modulo(self) -> int:
        """How many raw values the field can hold (a counter wraps at this)."""
        return 1 << self.length

    def raw(self, data: bytes) -> int:
        """The raw count of this (little-endian, unsigned) signal in a frame's payload."""
        if not self.little_endian or self.signed:
            raise NotImplementedError(f"signal {self.name}: only little-endian unsigned here")
        return (int.from_bytes(data, "little") >> self.start) & (self.modulo - 1)


@dataclass(frozen=True, slots=True)
class MessageLayout:
    """One message: its frame ID, its length and its signals in DBC order."""

    name: str
    frame_id: int
    length: int
    signals: tuple[SignalLayout, ...]

    def signal(self, name: str) -> SignalLayout:
        for signal in self.signals:
            if signal.name == name:
                return signal
        raise KeyError(name)

    def columns(self) -> dict[str, list[int] | list[float] | list[bool]]:
        """The layout as parallel columns, one entry per signal (what a generated, compiled
        pack/unpack takes as arrays)."""
        return {"start": [s.start for s in self.signals],
                "length": [s.length for s in self.signals],
                "little_endian": [s.little_endian for s in self.signals],
                "signed": [s.signed for s in self.signals],
                "scale": [s.scale for s in self.signals],
                "offset": [s.offset for s in self.signals],
                "raw_low": [s.raw_low for s in self.signals],
                "raw_high": [s.raw_high for s in self.signals]}


def signal_layout(signal: Signal) -> SignalLayout:
    """One signal's layout (the DBC check has made sure it has a range)."""
    if signal.minimum is None or signal.maximum is None:
        raise ValueError(f'signal "{signal.name}" has no range')
    scale, offset = float(signal.scale), float(signal.offset)
    minimum, maximum = float(signal.minimum), float(signal.maximum)
    raw_low, raw_high = sorted(((minimum - offset) / scale, (maximum - offset) / scale))
    return SignalLayout(
        name=signal.name, start=signal.start, length=signal.length,
        little_endian=signal.byte_order == "little_endian", signed=signal.is_signed,
        scale=scale, offset=offset, minimum=minimum, maximum=maximum,
        # the counts inside the range (a range end between two counts is not reachable)
        raw_low=math.ceil(raw_low - RAW_TOLERANCE), raw_high=math.floor(raw_high + RAW_TOLERANCE),
        choices=frozenset(int(k) for k in signal.choices) if signal.choices else None,
        integer_scaling=_integer_scaling(signal), float_raw=signal.conversion.is_float)


def _integer_scaling(signal: Signal) -> bool:
    """Whether cantools' conversion keeps whole numbers whole (its identity or integer
    conversion: a whole scale and offset on an integer raw value), so a decoded count stays
    an int and an encoded value is divided by an int."""
    conversion = signal.conversion
    return (not conversion.is_float and float(conversion.scale).is_integer()
            and float(conversion.offset).is_integer())


def message_layout(message: Message) -> MessageLayout:
    return MessageLayout(message.name, message.frame_id, message.length,
                         tuple(signal_layout(s) for s in message.signals))


def value_table(signal: Signal) -> type[enum.IntEnum]:
    """The signal's value table as an IntEnum named after the signal."""
    members: Mapping[str, int] = {str(label): int(value)
                                  for value, label in sorted((signal.choices or {}).items())}
    # the functional API makes a class, which typeshed cannot say
    return cast(type[enum.IntEnum], enum.IntEnum(signal.name, dict(members)))
