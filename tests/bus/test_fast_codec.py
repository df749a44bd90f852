"""The codec's fast paths give exactly what the cantools calls they replace give.

- the table CRC equals `cantools.autosar.compute_profile2_crc`, bit for bit, on random
  payloads of every message's length and for every data ID 0..255;
- frames encoded with strict=False (after our own range/finiteness checks) equal cantools'
  strict encode byte for byte, for random values, the range edges and .5 rounding cases;
- the decoder accepts exactly the frames whose every signal cantools decodes inside the DBC
  range (to half a raw step) and on its value table, and returns cantools' values, for random
  payloads (in and out of range, off the value tables).
"""

from __future__ import annotations

import random

import can
import pytest
from cantools.autosar import compute_profile2_crc

from hevhil.protocol.codec import Decoder, Encoder, profile2_crc
from hevhil.protocol.dbc import COUNTER, PROTOCOL_SIGNALS, STEP, load_dbc

DBC = load_dbc()
MESSAGES = [m.name for m in DBC.db.messages]


@pytest.mark.parametrize("name", MESSAGES)
def test_table_crc_equals_cantools_for_every_data_id(name: str) -> None:
    rng = random.Random(name)
    length = DBC.message(name).length
    for data_id in range(256):
        for _ in range(8):
            payload = bytes(rng.randrange(256) for _ in range(length))
            assert profile2_crc(payload, data_id) == compute_profile2_crc(payload, data_id)


def _edge_values(signal) -> list[float]:
    low, high, scale = float(signal.minimum), float(signal.maximum), float(signal.scale)
    offset = float(signal.offset)
    halves = [offset + (k + 0.5) * scale for k in range(int((low - offset) / scale),
                                                          int((low - offset) / scale) + 4)]
    halves += [offset + (k + 0.5) * scale for k in range(int((high - offset) / scale) - 4,
                                                           int((high - offset) / scale))]
    return [low, high, 0.0 if low <= 0.0 <= high else low, *halves,
            low + scale / 2, high - scale / 2, low + 1e-12, high - 1e-12]


@pytest.mark.parametrize("name", MESSAGES)
def test_encode_equals_cantools_strict_encode(name: str) -> None:
    message = DBC.message(name)
    rng = random.Random(f"enc-{name}")
    app = [s for s in message.signals if s.name not in PROTOCOL_SIGNALS]
    cases = [{s.name: rng.uniform(float(s.minimum), float(s.maximum)) for s in app}
             for _ in range(400)]
    for signal in app:
        for value in _edge_values(signal):
            if float(signal.minimum) <= value <= float(signal.maximum):
                cases.append({**cases[0], signal.name: value})
    has_step = DBC.has_step(name)
    encoder = Encoder(DBC, name)
    for k, values in enumerate(cases):
        counter = encoder.counter
        frame = encoder.encode(values, step=k if has_step else None)
        full = {**values, COUNTER: counter, "CRC": 0,
                **({STEP: k % DBC.step_modulo} if has_step else {})}
        expected = bytearray(message.encode(full, strict=True))
        expected[0] = compute_profile2_crc(bytes(expected), DBC.data_id[name])
        assert bytes(frame.data) == bytes(expected), values


def _expected(message, data: bytes) -> dict | None:
    """What cantools says of a payload, checked against the DBC's promise signal by signal."""
    values = message.decode(data, decode_choices=False)
    for signal in message.signals:
        value, half = values[signal.name], abs(float(signal.scale)) / 2
        if signal.choices and signal.name not in PROTOCOL_SIGNALS and value not in signal.choices:
            return None
        if not float(signal.minimum) - half <= value <= float(signal.maximum) + half:
            return None
    return values


@pytest.mark.parametrize("name", MESSAGES)
def test_decoder_accepts_what_cantools_decodes_in_range(name: str) -> None:
    message = DBC.message(name)
    rng = random.Random(f"dec-{name}")
    accepted = 0
    for _ in range(2000):
        data = bytearray(rng.randrange(256) for _ in range(message.length))
        data[0] = profile2_crc(data, DBC.data_id[name])
        frame = can.Message(arbitration_id=message.frame_id, data=data, is_extended_id=False)
        ours = Decoder(DBC).decode(frame, 0)  # a fresh receiver: its first frame, always new
        theirs = _expected(message, bytes(data))
        assert ours == theirs
        if ours is not None:
            accepted += 1
            assert all(type(ours[k]) is type(theirs[k]) for k in theirs)
    assert accepted > 0  # random payloads do land inside the ranges now and then
