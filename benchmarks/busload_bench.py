"""Section 5: bus load from the DBC and measured from a run, with each frame's exact length.

- static: `hevhil.tools.busload` (worst-case stuffing bound) at the DBC's 500 kbit/s;
- measured: frames/s and bit/s that really crossed in the realtime run, each frame's bits
  laid out (SOF, 11-bit ID, RTR, IDE, r0, DLC, data, CRC-15), stuffed after five equal bits
  as ISO 11898-1 does from SOF to the end of the CRC, plus the fixed 13-bit tail (CRC
  delimiter, ACK slot and delimiter, 7-bit EOF, 3-bit interframe space) busload also counts.
"""

from __future__ import annotations

import math

from hevhil.protocol.dbc import Dbc
from hevhil.tools.busload import bus_load

CRC15_POLY = 0x4599
TAIL_BITS = 13


def _bits(value: int, width: int) -> list[int]:
    return [(value >> i) & 1 for i in range(width - 1, -1, -1)]


def crc15(bits: list[int]) -> int:
    """CAN's CRC-15 over a bit sequence (SOF to the end of the data field)."""
    crc = 0
    for bit in bits:
        feedback = bit ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= CRC15_POLY
    return crc


def stuff_count(bits: list[int]) -> int:
    """Stuff bits a transmitter inserts: one after every run of five equal bits (stuff bits
    themselves start the next run)."""
    count, run, last = 0, 0, None
    for bit in bits:
        if bit == last:
            run += 1
        else:
            last, run = bit, 1
        if run == 5:
            count += 1
            last, run = 1 - bit, 1  # the stuff bit is the complement and counts in the next run
    return count


def frame_bits(arbitration_id: int, data: bytes) -> int:
    """Bits the standard-ID data frame takes on the bus, interframe space included."""
    if not 0 <= arbitration_id <= 0x7FF or len(data) > 8:
        raise ValueError(f"expected an 11-bit ID and at most 8 bytes, got "
                         f"0x{arbitration_id:X} with {len(data)} bytes")
    head = [0, *_bits(arbitration_id, 11), 0, 0, 0, *_bits(len(data), 4)]
    for byte in data:
        head += _bits(byte, 8)
    stuffed = head + _bits(crc15(head), 15)
    return len(stuffed) + stuff_count(stuffed) + TAIL_BITS





def static(dbc: Dbc) -> dict:
    result = bus_load(dbc.db)
    return {"bitrate": result.bitrate,
            "frames_per_s": sum(1000.0 / f.cycle_time_ms for f in result.frames),
            "bits_per_s": result.bits_per_s, "load_pct": 100.0 * result.load,
            "unscheduled": list(result.unscheduled)}


def measured(realtime: dict, bitrate: int) -> dict:
    probe = realtime.get("probe")
    if not probe:
        return {"error": "the realtime run did not finish", "load_pct": math.nan}
    return {"frames_per_s": probe["frames_per_s"], "bits_per_s": probe["bits_per_s"],
            "load_pct": 100.0 * probe["bits_per_s"] / bitrate, "wall_s": probe["wall_s"],
            "plant_frames_per_s": probe["plant_frames_per_s"],
            "ecu_frames_per_s": probe["ecu_frames_per_s"]}
