"""In-kernel ID filtering for python-can's udp_multicast bus, as SocketCAN does with CAN_RAW_FILTER.

python-can applies `can_filters` on udp_multicast in Python, after it has unpacked each
datagram, so a node pays for every frame on the group: a flood of 10,000 frames/s on a foreign
ID costs each receiver a good share of a core and, on a busy host, overflows its socket buffer
and loses the frames it needs. This module attaches a classic BPF socket filter that reads the
arbitration ID where python-can's msgpack layout puts it and drops, in the kernel, datagrams
whose standard ID bits match no filter. A datagram it does not recognise (too short, another
layout, junk) passes to python-can as before, to be unpacked or counted. The one difference
from python-can alone: a damaged datagram that still starts like a frame of a foreign ID is
dropped uncounted, as SocketCAN's kernel filter would drop it.

python-can has no such option, and no library builds BPF for this layout, so the program is
assembled here (about thirty instructions, plus one per ID). The layout is checked against
python-can's own `pack_message` at attach time; if it ever changes, or the kernel refuses the
program, no filter is attached and the bus line says so.
"""

from __future__ import annotations

import ctypes
import os
import socket
import struct
import sys
from collections.abc import Iterable

import can
from can.interfaces.udp_multicast.utils import pack_message

SO_ATTACH_FILTER = 26  # asm-generic/socket.h
UDP_HEADER = 8  # a UDP socket filter sees the datagram from its UDP header
ID_BITS = 0x7FF  # the standard-ID mask of hevhil's receive filters
# Classic BPF opcodes (linux/filter.h): load absolute, jump on constant, AND, return.
LD_W, LD_H, LD_B = 0x20, 0x28, 0x30
LD_LEN = 0x80  # A := the packet's length
JEQ, JGE, JA = 0x15, 0x35, 0x05
AND = 0x54
RET = 0x06
ACCEPT, DROP = 0xFFFFFFFF, 0
# msgpack of python-can's frame dict: a fixmap, "timestamp" and its float64, then
# "arbitration_id" and the ID as a positive fixint, uint8, uint16 or uint32.
_TIMESTAMP_KEY = b"\xa9timestamp"
_ID_KEY = b"\xaearbitration_id"
_FLOAT64 = 0xCB
ID_OFFSET = 1 + len(_TIMESTAMP_KEY) + 9 + len(_ID_KEY)  # 35
# A load past the end of the packet ends a BPF program with "drop", so shorter datagrams are
# passed before anything is loaded: the prefix, the ID's type byte and up to 4 bytes of ID.
MIN_LENGTH = UDP_HEADER + ID_OFFSET + 1 + 4
MAX_JUMP = 255  # a conditional jump's offsets are one byte
_ID_LOADS = {0xCC: LD_B, 0xCD: LD_H, 0xCE: LD_W}  # msgpack uint8 / uint16 / uint32


def layout_matches() -> bool:
    """True if python-can still packs frames the way the filter reads them."""
    fixmap = 0x80 | 11
    expected = (bytes([fixmap]) + _TIMESTAMP_KEY + bytes([_FLOAT64]) + struct.pack(">d", 1.5)
                + _ID_KEY + b"\xcd\x05\xa5")
    return _probe().startswith(expected)


# Where the prefix is checked: every byte of it but the timestamp's value (bytes 12-19).
_PREFIX_LOADS = ((LD_W, 0), (LD_W, 4), (LD_W, 8), (LD_W, 20), (LD_W, 24), (LD_W, 28),
                 (LD_H, 32), (LD_B, 34))
_WIDTH = {LD_W: 4, LD_H: 2, LD_B: 1}


def program(receive_ids: Iterable[int]) -> list[tuple[int, int, int, int]]:
    """The BPF instructions (code, jt, jf, k): accept a datagram unless it is a python-can
    frame whose ID & 0x7FF is none of `receive_ids`."""
    prefix = _probe()[:ID_OFFSET]
    asm = _Assembler()
    asm.emit(LD_LEN, 0, 0, 0)
    asm.emit(JGE, 0, "accept", MIN_LENGTH)
    for load, offset in _PREFIX_LOADS:  # not python-can's layout: let python-can judge it
        asm.emit(load, 0, 0, UDP_HEADER + offset)
        asm.emit(JEQ, 0, "accept", int.from_bytes(prefix[offset:offset + _WIDTH[load]], "big"))
    asm.emit(LD_B, 0, 0, UDP_HEADER + ID_OFFSET)  # a positive fixint is the ID itself
    asm.emit(JGE, "wide", "id", 0x80)
    asm.label("wide")
    for marker in _ID_LOADS:
        asm.emit(JEQ, f"load_{marker:x}", 0, marker)
    asm.emit(JA, 0, 0, "accept")  # a negative or float "ID": python-can decides
    for marker, load in _ID_LOADS.items():
        asm.label(f"load_{marker:x}")
        asm.emit(load, 0, 0, UDP_HEADER + ID_OFFSET + 1)
        asm.emit(JA, 0, 0, "id")
    asm.label("id")
    asm.emit(AND, 0, 0, ID_BITS)
    for can_id in sorted({i & ID_BITS for i in receive_ids}):
        asm.emit(JEQ, "accept", 0, can_id)
    asm.emit(RET, 0, 0, DROP)
    asm.label("accept")
    asm.emit(RET, 0, 0, ACCEPT)
    return asm.resolve()


def _probe() -> bytes:
    return pack_message(can.Message(timestamp=1.5, arbitration_id=0x5A5, is_extended_id=False))


class _Assembler:
    """Classic BPF with symbolic jump targets, resolved to relative offsets at the end."""

    def __init__(self) -> None:
        self.code: list[tuple[int, int | str, int | str, int | str]] = []
        self.labels: dict[str, int] = {}

    def emit(self, code: int, jt: int | str, jf: int | str, k: int | str) -> None:
        self.code.append((code, jt, jf, k))

    def label(self, name: str) -> None:
        self.labels[name] = len(self.code)

    def resolve(self) -> list[tuple[int, int, int, int]]:
        """The program with each label replaced by its offset from the next instruction;
        ValueError if a conditional jump is too long (a very long ID list)."""
        out = []
        for pc, (code, jt, jf, k) in enumerate(self.code):
            if code == JA:
                out.append((code, 0, 0, self._offset(k, pc)))
                continue
            true, false = self._offset(jt, pc), self._offset(jf, pc)
            if max(true, false) > MAX_JUMP:
                raise ValueError(f"a BPF jump of {max(true, false)} instructions "
                                 f"(at most {MAX_JUMP})")
            assert isinstance(k, int), f"a label ({k}) as the operand of a conditional jump"
            out.append((code, true, false, k))
        return out

    def _offset(self, target: int | str, pc: int) -> int:
        return target if isinstance(target, int) else self.labels[target] - pc - 1


def attach(bus: can.BusABC, receive_ids: list[int]) -> str:
    """Attach the filter to `bus`'s socket; a few words saying what was done.

    An empty `receive_ids` attaches nothing: python-can reads no filters as "everything".
    Whatever stops the filter leaves python-can's own filters doing the work, and says why."""
    if not receive_ids:
        return "no filters"
    if sys.platform != "linux":
        return "software filters: no socket filters on this OS"
    if not layout_matches():
        return "software filters: python-can's frame layout is not the one the kernel filter reads"
    try:
        instructions = program(receive_ids)
        packed = b"".join(struct.pack("HBBI", *ins) for ins in instructions)
        buffer = ctypes.create_string_buffer(packed, len(packed))  # the kernel copies it
        fprog = struct.pack("HP", len(instructions), ctypes.addressof(buffer))
        with socket.socket(fileno=os.dup(bus.fileno())) as sock:  # a second handle, same socket
            sock.setsockopt(socket.SOL_SOCKET, SO_ATTACH_FILTER, fprog)
    except (OSError, ValueError, struct.error) as exc:
        return f"software filters: the kernel filter was not attached ({exc})"
    return "receive IDs filtered in the kernel"
