"""The codec's per-message checks, generated from the same `PackingPlan` as the bit packing.

`Encoder.encode` and `Decoder.decode` used to loop in Python over each frame's signals, asking
per signal what the plan already knows (its range, its value table, its scaling): in a
profile of case III in process the codec was a third of the run and those loops more than a
quarter of the codec. The plan never changes while a node runs, so, as
`hevhil.protocol.packing` does for the bits, each message gets two functions written out as
source and compiled once:

- `encode(signals, counter, step)`: per application signal in DBC order, look it up, make it
  a float, and if it is outside the DBC range (NaN and infinities are) hand it to the
  codec's `_saturate`, which refuses a non-finite value and counts and clamps the rest; a
  missing signal goes to `_missing`, a missing Step to `_no_step` (the codec's EncodeErrors,
  in that order). Then the pack body itself: the payload bytes, CRC byte 0.
- `check(data)`: the raw counts, then per signal in DBC order its value table (application
  signals) and its range widened by half a raw step, scaled as cantools scales
  (`raw * scale + offset`, an int where cantools keeps ints). It returns the physical values
  by name and the raw alive counter, or the name of the first problem ("value_table",
  "range"). A range check no count of the field can fail is left out.

Same checks, same order and same arithmetic as the loops they replace: tests/protocol and
tests/bus hold them to cantools and to the codec's errors. `python -m hevhil.protocol.checked`
prints every message's source.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable, Mapping, Sequence

from hevhil.protocol.dbc import COUNTER, CRC, PROTOCOL_SIGNALS, STEP, load_dbc
from hevhil.protocol.packing import (
    FieldPlan,
    PackingPlan,
    field_expr,
    generated,
    helpers,
    pack_lines,
    packer,
    read_lines,
)

EncodeFunction = Callable[[Mapping[str, float], int, int | None], bytes]
Checked = tuple[dict[str, float], int] | str  # (values, raw alive counter) or the problem
CheckFunction = Callable[[bytes], Checked]


def _range(field: FieldPlan) -> tuple[float, float]:
    """The DBC range; finite, or NaN and infinities would pass the encoder's one comparison."""
    if not (math.isfinite(field.minimum) and math.isfinite(field.maximum)):
        raise ValueError(f"signal {field.name}: the DBC range must be finite")
    return field.minimum, field.maximum


# -- the encoder -------------------------------------------------------------------------------

def _value_lines(at: int, field: FieldPlan) -> list[str]:
    low, high = _range(field)
    name, var = field.name, f"v{at}"
    return [f"        {var} = _float(signals[{name!r}])",
            f"        if not {low!r} <= {var} <= {high!r}:  # outside, NaN or infinite",
            f"            {var} = _saturate({name!r}, {var}, {low!r}, {high!r})"]


def encode_source(plan: PackingPlan, step_modulo: int) -> str:
    """The generated `encode` of a plan: checks, saturation and packing in one function."""
    lines = ["def encode(signals, counter, step):",
             f'    """{plan.name}: application values checked and saturated, alive counter, Step'
             f'\n    -> {plan.length} payload bytes (CRC byte 0, set after)."""']
    app = [(i, f) for i, f in enumerate(plan.fields) if f.name not in PROTOCOL_SIGNALS]
    if app:  # a missing signal: KeyError at its lookup, after every signal before it
        lines.append("    try:")
        for at, field in app:
            lines += _value_lines(at, field)
        lines += ["    except KeyError:", "        raise _missing(signals) from None"]
    values = [f"v{i}" for i in range(len(plan.fields))]
    for i, field in enumerate(plan.fields):
        if field.name == CRC:
            values[i] = "0"
        elif field.name == COUNTER:
            values[i] = "counter"
        elif field.name == STEP:
            lines += ["    if step is None:", "        raise _no_step()"]
            values[i] = f"step % {step_modulo}"
    return "\n".join([*lines, *pack_lines(plan, values)]) + "\n"


def encode_function(plan: PackingPlan, step_modulo: int,
                    saturate: Callable[[str, float, float, float], float],
                    missing: Callable[[Mapping[str, float]], Exception],
                    no_step: Callable[[], Exception]) -> EncodeFunction:
    """`encode_source` compiled with the codec's saturation and errors (one encoder's own)."""
    namespace = {**helpers(plan), "_float": float, "_saturate": saturate, "_missing": missing,
                 "_no_step": no_step}
    source = encode_source(plan, step_modulo)
    encode: EncodeFunction = generated(source, f"<encode {plan.name}>", namespace)["encode"]  # type: ignore[assignment]
    return encode


# -- the decoder -------------------------------------------------------------------------------

def _physical_expr(field: FieldPlan, raw: str) -> str:
    """cantools' scaling (an int scale and offset keep an int: the plan's numbers are ints)."""
    return raw if field.identity else f"{raw} * {field.scale!r} + {field.offset!r}"


def _window(field: FieldPlan) -> tuple[float, float] | None:
    """The physical values that pass the range check (a range end plus half a raw step still
    rounds to the end), or None when every count of the field passes."""
    low, high = _range(field)
    half = abs(float(field.scale)) / 2
    low, high = low - half, high + half
    counts = ((-(1 << (field.length - 1)), (1 << (field.length - 1)) - 1) if field.signed
              else (0, field.mask))
    # raw * scale + offset is monotonic in raw, so the two end counts bound every other
    ends = [count * field.scale + field.offset for count in counts]
    return None if all(low <= end <= high for end in ends) else (low, high)


def _check_lines(at: int, field: FieldPlan) -> list[str]:
    raw, var = f"r{at}", f"p{at}"
    window = _window(field)
    note = "" if window is not None else ": every count in range"
    lines = [f"    {raw} = {field_expr(field)}  # {field.name}{note}"]
    if field.choices is not None and field.name not in PROTOCOL_SIGNALS:
        lines += [f"    if {raw} not in {{{', '.join(map(str, sorted(field.choices)))}}}:",
                  '        return "value_table"']
    if not field.identity:
        lines.append(f"    {var} = {_physical_expr(field, raw)}")
    if window is not None:
        lines += [f"    if not {window[0]!r} <= {raw if field.identity else var} "
                  f"<= {window[1]!r}:  # the range and half a raw step",
                  '        return "range"']
    return lines


def check_source(plan: PackingPlan) -> str:
    """The generated `check` of a plan: unpack, value tables, scaling and ranges."""
    lines = ["def check(data):",
             f'    """{plan.name}: {plan.length} payload bytes -> (physical values, raw alive '
             'counter),\n    or the first problem."""',
             *read_lines(plan)]
    for at, field in enumerate(plan.fields):
        lines += _check_lines(at, field)
    values = ", ".join(f"{f.name!r}: {'r' if f.identity else 'p'}{i}"
                       for i, f in enumerate(plan.fields))
    counter = next((i for i, f in enumerate(plan.fields) if f.name == COUNTER), None)
    if counter is None:
        raise ValueError(f"message {plan.name}: no {COUNTER}, which the decoder's state needs")
    lines.append(f"    return {{{values}}}, r{counter}")
    return "\n".join(lines) + "\n"


@functools.cache
def check_function(plan: PackingPlan) -> CheckFunction:
    """`check_source` compiled, once per plan (every Decoder of the same DBC shares it)."""
    source = check_source(plan)
    check: CheckFunction = generated(source, f"<check {plan.name}>", helpers(plan))["check"]  # type: ignore[assignment]
    return check


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m hevhil.protocol.checked [DBC]`: every message's generated encode and check
    (default: the project's DBC)."""
    args = sys.argv[1:] if argv is None else list(argv)
    dbc = load_dbc(args[0] if args else None)
    for layout in dbc.layouts.values():
        plan = packer(layout).plan
        print(f"# {layout.name} (frame 0x{layout.frame_id:03X}, {layout.length} bytes)")
        print(encode_source(plan, dbc.step_modulo))
        print(check_source(plan))
    return 0


if __name__ == "__main__":
    sys.exit(main())
