"""Bit packing of the DBC's frames, generated from the layout read from the DBC.

cantools' `Message.encode/decode` was most of the codec's time (a dict of raw values, two
bitstruct formats, a conversion object per signal, every call). The layout never changes
while a node runs, so each message gets a `PackingPlan` (per signal its shift and mask in the
payload read as one integer, its signedness, and cantools' own scale and offset), and from
that plan two small Python functions, written out as source and compiled once:

- `pack(v0, v1, ...)`: physical values in DBC signal order -> the payload bytes, each value
  rounded to its raw count as cantools rounds (`round((value - offset) / scale)`, Python's
  half-to-even; a whole scale and offset keep whole numbers exact, as cantools' integer
  conversion does), packed with padding bits 0 (cantools' `padding=False`);
- `unpack_raw(data)`: payload bytes -> the raw counts in DBC signal order, as a tuple.

The plan also carries each signal's DBC range and value table, from which
`hevhil.protocol.checked` generates the codec's checks around these same lines (`pack_lines`,
`read_lines`, `field_expr`).

`Packer.unpack` scales the raw counts as cantools does (`raw * scale + offset`, an integer
scale and offset giving an int). `Packer.source` is the generated text (`python -m
hevhil.protocol.packing` prints it for every message). Generated source rather than a loop
over (shift, mask, scale, offset) tuples because, on the same plans, it measured 1.7-2.2x as
fast to pack and 4-5x as fast to unpack (0.6-1.4 us and 0.3-0.5 us a frame, against
1.3-2.5 us and 1.3-2.4 us: `python -m benchmarks.packing_choice`). Written by
hand rather than taken from a library because cantools' own packing, the well-kept one, is
what it replaces for speed. The numbers are written with `repr`, which gives back the very
same float, so the arithmetic is the plan's, bit for bit.

tests/protocol/test_packing.py holds both functions to cantools, byte for byte and value
for value, on random values for every message of the DBC and of a DBC with big-endian and
signed signals. Raw IEEE-float signals (SIG_VALTYPE_) have no plan: refused when built.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from hevhil.errors import HevhilError
from hevhil.protocol.layout import MessageLayout, SignalLayout


class FieldOverflowError(HevhilError, OverflowError):
    """A raw count does not fit its signal's bits (cantools raises OverflowError there too)."""


@dataclass(frozen=True, slots=True)
class FieldPlan:
    """One signal's place and scaling: raw = (payload_int >> shift) & mask, two's complement
    if signed; physical = raw * scale + offset."""

    name: str
    shift: int  # the field's lowest bit in the payload read as one integer (see big_endian)
    length: int
    big_endian: bool  # read from the payload as a big-endian integer, else little-endian
    signed: bool
    scale: int | float  # int when cantools keeps whole numbers whole (its integer conversion)
    offset: int | float
    minimum: float  # the DBC range (the codec's checks: `hevhil.protocol.checked`)
    maximum: float
    choices: frozenset[int] | None  # the value table's numbers, if the signal has one

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1

    @property
    def identity(self) -> bool:
        """Scale 1, offset 0, whole numbers: the raw count is the value."""
        return isinstance(self.scale, int) and self.scale == 1 and self.offset == 0


@dataclass(frozen=True, slots=True)
class PackingPlan:
    """One message's plan: its payload length and one FieldPlan per signal, in DBC order."""

    name: str
    length: int
    fields: tuple[FieldPlan, ...]


def field_plan(signal: SignalLayout, payload_bytes: int) -> FieldPlan:
    """Where `signal` sits in a payload of `payload_bytes` read as one integer."""
    if signal.float_raw:
        raise NotImplementedError(f"signal {signal.name}: raw IEEE floats are not packed here")
    if signal.little_endian:
        shift = signal.start
    else:
        # cantools' big-endian start is the MSB's bit in byte-wise "sawtooth" numbering;
        # counted from the payload's first bit (network order) it is this one.
        msb = 8 * (signal.start // 8) + 7 - signal.start % 8
        shift = 8 * payload_bytes - (msb + signal.length)
    if shift < 0 or shift + signal.length > 8 * payload_bytes:
        raise ValueError(f"signal {signal.name}: bits outside the {payload_bytes}-byte payload")
    whole = signal.integer_scaling
    return FieldPlan(signal.name, shift, signal.length, not signal.little_endian, signal.signed,
                     scale=int(signal.scale) if whole else signal.scale,
                     offset=int(signal.offset) if whole else signal.offset,
                     minimum=signal.minimum, maximum=signal.maximum, choices=signal.choices)


def packing_plan(layout: MessageLayout) -> PackingPlan:
    return PackingPlan(layout.name, layout.length,
                       tuple(field_plan(s, layout.length) for s in layout.signals))


# -- the generated source ----------------------------------------------------------------------

def _describe(field: FieldPlan) -> str:
    order = "big" if field.big_endian else "little"
    sign = "signed" if field.signed else "unsigned"
    return (f"{field.name}: {field.length} bits at {field.shift} ({order}-endian int), {sign}, "
            f"scale {field.scale!r}, offset {field.offset!r}")


def _raw_expr(field: FieldPlan, value: str) -> str:
    """cantools' rounding of a physical value to its raw count."""
    if field.identity:
        return f"_round({value})"
    return f"_round(({value} - {field.offset!r}) / {field.scale!r})"


def _overflow_expr(field: FieldPlan, raw: str) -> str:
    """Nonzero when `raw` does not fit the field (a negative one too, if unsigned)."""
    if field.signed:
        return f"(({raw} + {1 << (field.length - 1)}) >> {field.length})"
    return f"({raw} >> {field.length})"


def _placed_expr(field: FieldPlan, raw: str) -> str:
    masked = f"({raw} & {field.mask:#x})" if field.signed else raw
    return f"{masked} << {field.shift}" if field.shift else masked


def pack_lines(plan: PackingPlan, values: Sequence[str]) -> list[str]:
    """The body of a pack: the expressions `values` (one per field, in DBC order) rounded to
    raw counts, checked to fit and placed; it returns the payload bytes."""
    fields = plan.fields
    lines = [f"    r{i} = {_raw_expr(f, v)}  # {_describe(f)}"
             for i, (f, v) in enumerate(zip(fields, values, strict=True))]
    overflow = " | ".join(_overflow_expr(f, f"r{i}") for i, f in enumerate(fields))
    raws = ", ".join(f"r{i}" for i in range(len(fields)))
    lines += [f"    if {overflow}:", f"        raise _overflow(({raws},))"]
    little = [_placed_expr(f, f"r{i}") for i, f in enumerate(fields) if not f.big_endian]
    big = [_placed_expr(f, f"r{i}") for i, f in enumerate(fields) if f.big_endian]
    lines.append(f"    little = {' | '.join(little) or '0'}")
    if not big:
        lines.append(f'    return little.to_bytes({plan.length}, "little")')
        return lines
    # big-endian fields are placed in the payload read big-endian, then the two are merged
    lines += [f"    big = {' | '.join(big)}",
              f'    return (little | _from_bytes(big.to_bytes({plan.length}, "big"), "little"))'
              f'.to_bytes({plan.length}, "little")']
    return lines


def _pack_source(plan: PackingPlan) -> list[str]:
    values = [f"v{i}" for i in range(len(plan.fields))]
    return [f"def pack({', '.join(values)}):",
            f'    """{plan.name}: physical values in DBC order -> {plan.length} payload bytes."""',
            *pack_lines(plan, values)]


def field_expr(field: FieldPlan) -> str:
    """The field's raw count, from the payload read as `little` and/or `big` (read_lines)."""
    source = "big" if field.big_endian else "little"
    shifted = f"{source} >> {field.shift}" if field.shift else source
    raw = f"{shifted} & {field.mask:#x}"
    if field.signed:  # two's complement: flip the sign bit, then take it off again
        sign = 1 << (field.length - 1)
        return f"(({raw}) ^ {sign:#x}) - {sign:#x}"
    return raw


def read_lines(plan: PackingPlan) -> list[str]:
    """`data` read as the one or two integers the fields are cut from."""
    return [f'    {order} = _from_bytes(data, "{order}")' for order in ("little", "big")
            if any(f.big_endian == (order == "big") for f in plan.fields)]


def _unpack_source(plan: PackingPlan) -> list[str]:
    lines = ["def unpack_raw(data):",
             f'    """{plan.name}: {plan.length} payload bytes -> raw counts in DBC order."""',
             *read_lines(plan), "    return ("]
    lines += [f"        {field_expr(f)},  # {f.name}" for f in plan.fields]
    lines.append("    )")
    return lines


def plan_source(plan: PackingPlan) -> str:
    """The generated `pack` and `unpack_raw` of a plan (what `Packer.source` shows)."""
    return "\n".join([*_pack_source(plan), "", "", *_unpack_source(plan)]) + "\n"


# -- the compiled packer -----------------------------------------------------------------------

def overflow_error(plan: PackingPlan, raws: Sequence[int]) -> FieldOverflowError:
    """The error for the first raw count that does not fit its field."""
    for field, raw in zip(plan.fields, raws, strict=True):
        low, high = (-(1 << (field.length - 1)), (1 << (field.length - 1)) - 1) \
            if field.signed else (0, field.mask)
        if not low <= raw <= high:
            return FieldOverflowError(f'message "{plan.name}": signal "{field.name}" '
                                      f"raw value {raw} does not fit {field.length} bits "
                                      f"({low}..{high})")
    return FieldOverflowError(f'message "{plan.name}": a raw value does not fit')


def helpers(plan: PackingPlan) -> dict[str, object]:
    """The names the lines of `pack_lines` and `read_lines` use, for a namespace to run them."""
    return {"_round": round, "_from_bytes": int.from_bytes,
            "_overflow": functools.partial(overflow_error, plan)}


def generated(source: str, filename: str, namespace: dict[str, object]) -> dict[str, object]:
    """`namespace` once `source` has run in it (the functions it defines added)."""
    exec(compile(source, filename, "exec"), namespace)  # noqa: S102
    return namespace


class Packer:
    """One message's generated pack/unpack, compiled once from its plan."""

    def __init__(self, plan: PackingPlan) -> None:
        self.plan = plan
        self.names = tuple(f.name for f in plan.fields)
        self.source = plan_source(plan)
        namespace = generated(self.source, f"<packing plan {plan.name}>", helpers(plan))
        self.pack: Callable[..., bytes] = namespace["pack"]  # type: ignore[assignment]
        self.unpack_raw: Callable[[bytes], tuple[int, ...]] = namespace["unpack_raw"]  # type: ignore[assignment]
        self._scaling = tuple((f.scale, f.offset) for f in plan.fields)

    def unpack(self, data: bytes) -> dict[str, int | float]:
        """Physical values by signal name, as cantools' decode scales them (no value table)."""
        return {name: raw * scale + offset for name, raw, (scale, offset)
                in zip(self.names, self.unpack_raw(data), self._scaling, strict=True)}


@functools.cache
def packer(layout: MessageLayout) -> Packer:
    """The packer of a message layout, built once per layout (every Encoder and Decoder of the
    same DBC shares it)."""
    return Packer(packing_plan(layout))


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m hevhil.protocol.packing [DBC]`: every message's generated source (the
    debug dump of the plans; default: the project's DBC)."""
    from hevhil.protocol.dbc import load_dbc  # the dump alone reads the DBC itself

    args = sys.argv[1:] if argv is None else list(argv)
    dbc = load_dbc(args[0] if args else None)
    for layout in dbc.layouts.values():
        print(f"# {layout.name} (frame 0x{layout.frame_id:03X}, {layout.length} bytes)")
        print(packer(layout).source)
    return 0


if __name__ == "__main__":
    sys.exit(main())
