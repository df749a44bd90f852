"""Encoder and Decoder on the generated packer behave as they did on cantools.

- `Encoder.encode` of random values, in range and beyond it, gives cantools' bytes for the
  values saturated to the DBC range (`encode(strict=False)`, then the profile-2 CRC), and
  counts each saturated value once;
- `Decoder.decode` of a stream of frames gives the values cantools decodes, down to each
  value's type and last bit, or None for a frame cantools decodes out of range.
(tests/bus/test_fast_codec.py and test_codec.py keep holding the codec's other promises.)
"""

from __future__ import annotations

import random
from collections import Counter

import can
import pytest

from hevhil.protocol.codec import Decoder, Encoder, profile2_crc
from hevhil.protocol.dbc import COUNTER, CRC, PROTOCOL_SIGNALS, STEP, load_dbc

DBC = load_dbc()
MESSAGES = [m.name for m in DBC.db.messages]
FRAMES = 2000


@pytest.mark.parametrize("name", MESSAGES)
def test_encode_saturates_then_gives_cantools_bytes(name: str) -> None:
    message, layout = DBC.message(name), DBC.layout(name)
    app = [s for s in layout.signals if s.name not in PROTOCOL_SIGNALS]
    rng = random.Random(f"encoder-{name}")
    encoder, expected_saturated = Encoder(DBC, name), Counter[str]()
    for k in range(FRAMES):
        span = {s.name: s.maximum - s.minimum for s in app}
        values = {s.name: rng.uniform(s.minimum - span[s.name] / 4, s.maximum + span[s.name] / 4)
                  for s in app}
        clamped = {s.name: min(max(values[s.name], s.minimum), s.maximum) for s in app}
        expected_saturated.update(n for n in values if values[n] != clamped[n])
        full = {**clamped, COUNTER: encoder.counter, CRC: 0,
                **({STEP: k % DBC.step_modulo} if DBC.has_step(name) else {})}
        expected = bytearray(message.encode(full, strict=False))
        expected[0] = profile2_crc(expected, DBC.data_id[name])
        assert bytes(encoder.encode(values, step=k).data) == bytes(expected), values
    assert encoder.saturated == expected_saturated


def _with_counter(data: bytes, counter, k: int) -> bytearray:  # noqa: ANN001 - its layout
    """`data` with the alive counter set to k's (the next one each frame: always used)."""
    word = int.from_bytes(data, "little") & ~((counter.modulo - 1) << counter.start)
    word |= (k % counter.modulo) << counter.start
    return bytearray(word.to_bytes(len(data), "little"))


@pytest.mark.parametrize("name", MESSAGES)
def test_decode_gives_cantools_values_bit_for_bit(name: str) -> None:
    message, layout = DBC.message(name), DBC.layout(name)
    rng = random.Random(f"decoder-{name}")
    decoder, accepted = Decoder(DBC), 0
    half = {s.name: abs(s.scale) / 2 for s in layout.signals}
    for _ in range(FRAMES):
        # the next counter and a cycle later than the last frame used: always new and in time
        data = _with_counter(rng.randbytes(message.length), layout.signal(COUNTER), accepted)
        data[0] = profile2_crc(data, DBC.data_id[name])
        frame = can.Message(arbitration_id=message.frame_id, data=data, is_extended_id=False)
        ours = decoder.decode(frame, accepted * DBC.cycle_ns(name))
        theirs = message.decode(bytes(data), decode_choices=False)
        inside = all(s.minimum - half[s.name] <= theirs[s.name] <= s.maximum + half[s.name]
                     and (s.choices is None or s.name in PROTOCOL_SIGNALS
                          or theirs[s.name] in s.choices) for s in layout.signals)
        if not inside:
            assert ours is None
            continue
        accepted += 1
        assert ours is not None
        assert {n: (type(v), repr(v)) for n, v in ours.items()} == \
               {n: (type(v), repr(v)) for n, v in theirs.items()}
    assert accepted > 0
