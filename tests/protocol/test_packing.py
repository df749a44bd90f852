"""The generated packer gives cantools' bytes and values, bit for bit, for every message.

Against cantools' `Message.encode(strict=False)` (what the codec called before) and
`Message.decode`, seeded:
- for every message of the project's DBC, thousands of random physical values inside each
  signal's DBC range, on the raw grid and halfway between two counts (the rounding ties),
  beyond the DBC range but inside the field (same bytes), and beyond the field (both refuse);
- random payloads unpacked to the same raw counts and scaled to the same values, down to
  the type and the float's last bit (compared by `repr`, which tells -0.0 from 0.0);
- the same for a DBC of big-endian, signed, negative-scale and byte-crossing signals, which
  the project's DBC does not have.
"""

from __future__ import annotations

import random

import cantools
import pytest
from cantools.database.can import Message

from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.layout import message_layout
from hevhil.protocol.packing import FieldOverflowError, Packer, packer, packing_plan

DBC = load_dbc()
MESSAGES = [m.name for m in DBC.db.messages]
FRAMES = 3000  # random frames a message and a kind of value

# Big-endian (Motorola) and signed signals, crossing bytes, a negative scale, a 1-bit one and
# a full 64-bit field: the layouts the project's DBC lacks, held to cantools as well.
OTHER_DBC = """VERSION ""
BU_: A B
BO_ 256 Mixed: 8 A
 SG_ BigU : 7|12@0+ (0.5,-100) [-100|1947.5] "" B
 SG_ BigS : 11|9@0- (0.25,0) [-64|63.75] "" B
 SG_ LittleS : 26|13@1- (-0.1,5) [-404.5|414.6] "" B
 SG_ Flag : 39|1@1+ (1,0) [0|1] "" B
 SG_ LittleU : 40|8@1+ (3,-7) [-7|758] "" B
 SG_ BigTail : 53|14@0- (1,0) [-8192|8191] "" B
BO_ 257 Wide: 8 A
 SG_ All : 0|64@1+ (1,0) [0|18446744073709551615] "" B
BO_ 258 WideBig: 8 B
 SG_ AllSigned : 7|64@0- (1,0) [-9223372036854775808|9223372036854775807] "" A
"""
OTHER = cantools.database.load_string(OTHER_DBC, database_format="dbc")
ALL = [(DBC.message(name), DBC.layout(name)) for name in MESSAGES] + \
      [(m, message_layout(m)) for m in OTHER.messages]
IDS = [m.name for m, _ in ALL]


def _field_span(signal, layout_signal) -> tuple[float, float]:  # noqa: ANN001 - cantools', ours
    """The physical values whose raw counts fit the signal's bits, low to high."""
    low, high = ((-(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1)
                 if signal.is_signed else (0, (1 << signal.length) - 1))
    ends = sorted((low * layout_signal.scale + layout_signal.offset,
                   high * layout_signal.scale + layout_signal.offset))
    return ends[0], ends[1]


def _value(rng: random.Random, kind: str, signal, laid) -> float:  # noqa: ANN001
    """One random physical value of `kind` for a signal (cantools' and our layout of it)."""
    low, high = _field_span(signal, laid)
    half = abs(laid.scale) / 2
    if kind == "in_range":
        return rng.uniform(laid.minimum, laid.maximum)
    if kind in ("on_grid", "tie"):  # a whole count, or exactly half-way to the next one
        count = rng.randint(laid.raw_low, max(laid.raw_low, laid.raw_high - 1))
        return laid.offset + (count + (0.5 if kind == "tie" else 0.0)) * laid.scale
    if kind == "beyond_range":  # outside the DBC range, still inside the field
        return rng.uniform(low, high)
    # beyond the field: past an end by a few counts (a 64-bit end: by more than a float's step)
    margin = rng.uniform(3, 50) * max(half, max(abs(low), abs(high)) * 1e-12)
    return rng.choice((low - margin, high + margin))


def _row(rng: random.Random, kind: str, message: Message, layout) -> dict[str, float]:  # noqa: ANN001
    return {s.name: _value(rng, kind, s, laid) for s, laid in zip(message.signals,
                                                                    layout.signals, strict=True)}


def _theirs(message: Message, values: dict[str, float]) -> bytes | type[Exception]:
    try:
        return message.encode(values, strict=False)
    except OverflowError as exc:  # bitstruct: a raw count that does not fit its bits
        return type(exc)


def _ours(ours: Packer, values: dict[str, float]) -> bytes | type[Exception]:
    try:
        return ours.pack(*values.values())
    except FieldOverflowError:
        return OverflowError


@pytest.mark.parametrize(("message", "layout"), ALL, ids=IDS)
@pytest.mark.parametrize("kind", ["in_range", "on_grid", "tie", "beyond_range"])
def test_pack_gives_cantools_bytes(message: Message, layout, kind: str) -> None:  # noqa: ANN001
    ours = Packer(packing_plan(layout))
    rng = random.Random(f"pack-{kind}-{message.name}")
    refused = 0
    for _ in range(FRAMES):
        values = _row(rng, kind, message, layout)
        expected = _theirs(message, values)
        assert _ours(ours, values) == expected, values
        refused += expected is OverflowError
    # the project's DBC ranges fit their fields (a 64-bit range end as a float need not)
    assert refused == 0 or kind == "beyond_range" or message.name not in MESSAGES


@pytest.mark.parametrize(("message", "layout"), ALL, ids=IDS)
def test_pack_refuses_what_does_not_fit_as_cantools_does(message: Message, layout) -> None:  # noqa: ANN001
    ours = Packer(packing_plan(layout))
    rng = random.Random(f"overflow-{message.name}")
    base = _row(rng, "in_range", message, layout)
    for signal, laid in zip(message.signals, layout.signals, strict=True):
        for _ in range(FRAMES // 10):
            values = {**base, signal.name: _value(rng, "beyond_field", signal, laid)}
            assert _theirs(message, values) is OverflowError, values
            with pytest.raises(FieldOverflowError, match=f'signal "{signal.name}"'):
                ours.pack(*values.values())


def _exact(values: dict[str, object]) -> dict[str, tuple[type, str]]:
    """Each value's type and repr: equal only if bit for bit the same number."""
    return {name: (type(value), repr(value)) for name, value in values.items()}


@pytest.mark.parametrize(("message", "layout"), ALL, ids=IDS)
def test_unpack_gives_cantools_raw_counts_and_values(message: Message, layout) -> None:  # noqa: ANN001
    ours = packer(layout)
    rng = random.Random(f"unpack-{message.name}")
    for _ in range(FRAMES):
        data = rng.randbytes(message.length)
        raw = message.decode(data, decode_choices=False, scaling=False)
        assert dict(zip(ours.names, ours.unpack_raw(data), strict=True)) == raw
        assert _exact(dict(zip(ours.names, ours.unpack_raw(data), strict=True))) == _exact(raw)
        assert _exact(ours.unpack(data)) == _exact(message.decode(data, decode_choices=False))


@pytest.mark.parametrize(("message", "layout"), ALL, ids=IDS)
def test_pack_undoes_unpack(message: Message, layout) -> None:  # noqa: ANN001
    ours = packer(layout)
    rng = random.Random(f"roundtrip-{message.name}")
    for _ in range(FRAMES // 10):
        data = rng.randbytes(message.length)
        packed = ours.pack(*ours.unpack(data).values())  # unused bits come back 0
        assert ours.unpack_raw(packed) == ours.unpack_raw(data)
        assert ours.pack(*ours.unpack(packed).values()) == packed


def test_a_raw_float_signal_has_no_plan() -> None:
    db = cantools.database.load_string(
        'VERSION ""\nBU_: A\nBO_ 1 F: 4 A\n SG_ X : 0|32@1- (1,0) [-1000|1000] "" A\n'
        "SIG_VALTYPE_ 1 X : 1;\n", database_format="dbc")
    with pytest.raises(NotImplementedError, match="signal X: raw IEEE floats"):
        packing_plan(message_layout(db.messages[0]))


def test_every_message_has_its_generated_source_to_read(capsys: pytest.CaptureFixture[str]) -> None:
    from hevhil.protocol.packing import main

    assert main([]) == 0
    dump = capsys.readouterr().out
    for name in MESSAGES:
        assert f"# {name} (frame" in dump
        assert f'"""{name}: physical values in DBC order' in dump
