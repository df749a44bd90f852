"""The codec's packer, chosen by measurement: generated source (`hevhil.protocol.packing`, what
the codec uses) against a generic interpreter looping over the same plan's fields.

    python -m benchmarks.packing_choice [--calls N]

Per message of the DBC, one random frame inside the ranges, packed and unpacked N times by
each (best of 5, us a call); both must give the same bytes and raw counts first. Prints a
Markdown table. The interpreter is here only to be measured against.
"""

from __future__ import annotations

import argparse
import random
import sys
import timeit
from collections.abc import Callable, Sequence

from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.packing import FieldOverflowError, Packer, PackingPlan, packer

REPEATS = 5


def interpreter(plan: PackingPlan) -> tuple[Callable[..., bytes], Callable[[bytes], tuple]]:
    """pack/unpack_raw as one loop over (shift, mask, bits, scale, offset) per field, on a
    single int (little-endian unsigned fields only: the project's DBC has no other)."""
    if any(f.big_endian or f.signed for f in plan.fields):
        raise NotImplementedError("the interpreter measures little-endian unsigned fields only")
    rows = tuple((f.shift, f.mask, f.length, f.scale, f.offset) for f in plan.fields)
    length = plan.length

    def pack(*values: float) -> bytes:
        word = 0
        for (shift, _mask, bits, scale, offset), value in zip(rows, values, strict=True):
            raw = round((value - offset) / scale)
            if raw >> bits:
                raise FieldOverflowError(f"raw value {raw} does not fit {bits} bits")
            word |= raw << shift
        return word.to_bytes(length, "little")

    def unpack_raw(data: bytes) -> tuple[int, ...]:
        word = int.from_bytes(data, "little")
        return tuple(word >> shift & mask for shift, mask, *_ in rows)

    return pack, unpack_raw


def _us(fn: Callable[[], object], calls: int) -> float:
    return min(timeit.repeat(fn, number=calls, repeat=REPEATS)) / calls * 1e6


def _timings(generated: Packer, interpreted: tuple[Callable[..., bytes], Callable[[bytes], tuple]],
             values: list[float], data: bytes, calls: int) -> dict[str, float]:
    pack, unpack_raw = interpreted
    return {"generated_pack_us": _us(lambda: generated.pack(*values), calls),
            "interpreter_pack_us": _us(lambda: pack(*values), calls),
            "generated_unpack_us": _us(lambda: generated.unpack_raw(data), calls),
            "interpreter_unpack_us": _us(lambda: unpack_raw(data), calls)}


def run(calls: int, seed: int = 1) -> list[dict]:
    rng, rows = random.Random(seed), []
    for layout in load_dbc().layouts.values():
        generated = packer(layout)
        pack, unpack_raw = interpreter(generated.plan)
        values = [rng.uniform(s.minimum, s.maximum) for s in layout.signals]
        data = generated.pack(*values)
        if pack(*values) != data or unpack_raw(data) != generated.unpack_raw(data):
            raise AssertionError(f"{layout.name}: the interpreter and the generated code differ")
        rows.append({"message": layout.name, "signals": len(layout.signals),
                     **_timings(generated, (pack, unpack_raw), values, data, calls)})
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.packing_choice",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=100_000, help="calls a timing (default "
                        "100000)")
    args = parser.parse_args(argv)
    print("| message | signals | pack: generated | interpreter | unpack: generated | "
          "interpreter |\n|---|---|---|---|---|---|")
    for r in run(args.calls):
        print(f"| {r['message']} | {r['signals']} | {r['generated_pack_us']:.2f} us | "
              f"{r['interpreter_pack_us']:.2f} us | {r['generated_unpack_us']:.2f} us | "
              f"{r['interpreter_unpack_us']:.2f} us |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
