"""Section 4: per-frame cost of our codec beside plain cantools, for every message.

Ours: `Encoder.encode` (range saturation, counter, Step, E2E profile-2 CRC) and
`Decoder.decode` (kind, DLC, CRC, raw range, value table, counter state). Plain cantools:
`Message.encode(strict=True)` and `Message.decode`, no E2E. Values are random within each
signal's DBC range, drawn once, so both sides encode the same frames.

    python -m benchmarks.codec_bench [--frames N] [--json FILE]   # this section alone
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from hevhil.protocol.codec import Decoder, Encoder
from hevhil.protocol.dbc import COUNTER, CRC, PROTOCOL_SIGNALS, STEP, Dbc, load_dbc


def _values(dbc: Dbc, name: str, rng: random.Random, n: int) -> list[dict[str, float]]:
    signals = [s for s in dbc.layout(name).signals if s.name not in PROTOCOL_SIGNALS]
    return [{s.name: rng.uniform(s.minimum, s.maximum) if s.choices is None
             else rng.choice(sorted(s.choices)) for s in signals} for _ in range(n)]


REPEATS = 5


def _per_call_us(fn, items) -> float:
    """Best of REPEATS passes (as timeit advises: the others only add the machine's noise)."""
    best: int | None = None
    for _ in range(REPEATS):
        started = time.perf_counter_ns()
        for item in items:
            fn(item)
        elapsed = time.perf_counter_ns() - started
        best = elapsed if best is None else min(best, elapsed)
    assert best is not None
    return best / len(items) / 1e3


def bench_message(dbc: Dbc, name: str, n: int, rng: random.Random) -> dict:
    message = dbc.message(name)
    values = _values(dbc, name, rng, n)
    encoder = Encoder(dbc, name)
    has_step = dbc.has_step(name)
    step = 0 if has_step else None
    frames = [encoder.encode(v, step) for v in values]  # warm-up, and the frames to decode
    encoder = Encoder(dbc, name)
    ours_enc = _per_call_us(lambda v: encoder.encode(v, step), values)
    decoder = Decoder(dbc)  # every message: the receiving node's checks, for either side
    clock = iter(range(0, 10**12, 1_000_000))
    ours_dec = _per_call_us(lambda f: decoder.decode(f, next(clock)), frames)
    full = [{**v, COUNTER: 0, CRC: 0, **({STEP: 0} if has_step else {})} for v in values]
    plain_enc = _per_call_us(lambda v: message.encode(v, strict=True), full)
    payloads = [bytes(f.data) for f in frames]
    plain_dec = _per_call_us(message.decode, payloads)
    return {"message": name, "frames": n, "ours_encode_e2e_us": ours_enc,
            "cantools_encode_us": plain_enc, "ours_decode_check_us": ours_dec,
            "cantools_decode_us": plain_dec}


def run(dbc: Dbc, n: int, seed: int = 8) -> dict:
    rng = random.Random(seed)
    return {"rows": [bench_message(dbc, m.name, n, rng) for m in dbc.db.messages]}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.codec_bench",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000, help="frames a message (default "
                        "2000, the full benchmark's)")
    parser.add_argument("--json", type=Path, help="write the result to this file")
    args = parser.parse_args(argv)
    result = run(load_dbc(), args.frames)
    print(f"{'message':<16} {'ours enc':>9} {'cantools enc':>13} {'ours dec':>9} "
          f"{'cantools dec':>13}  (us a frame, best of {REPEATS})")
    for row in result["rows"]:
        print(f"{row['message']:<16} {row['ours_encode_e2e_us']:>9.2f} "
              f"{row['cantools_encode_us']:>13.2f} {row['ours_decode_check_us']:>9.2f} "
              f"{row['cantools_decode_us']:>13.2f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
