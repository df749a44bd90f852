"""Worst-case bus load of a classical CAN bus, computed from a DBC's cycle times.

Frame lengths use the worst-case bit-stuffing bound of Davis, Burns, Bril and Lukkien,
"Controller Area Network (CAN) schedulability analysis: refuted, revisited and revised",
Real-Time Systems 35 (2007), Eq. (1): C = g + 8s + 13 + floor((g + 8s - 1) / 4) bits, with
g = 34 (11-bit ID) or 54 (29-bit ID) stuffable header bits and s data bytes. It counts SOF to
EOF plus the 3-bit interframe space, so it is the bus time a frame really occupies.

Run `hevhil busload [DBC] [--bitrate N] [--uds-rate R]` (or `python -m hevhil.tools.busload`)
to print the table.

Diagnostic traffic (UDS over ISO-TP, `hevhil.protocol.uds.catalog`) is not in the DBC and has no
cycle: it has a budget of its own, DIAGNOSTIC_BUDGET beside the cyclic frames' BUDGET, counted as
a tester making R single-frame requests per second, each a request on 0x7E0 and an answer on
0x7E8, both padded to 8 bytes. Its IDs are above every DBC ID (a test holds them there), so on
CAN they lose arbitration to any cyclic frame that is waiting: a diagnostic frame can delay a
cyclic one by at most its own length once it has started, the blocking the lowest-priority
frame of any bus causes, and never takes the cyclic frames' share. The table shows the
diagnostic load beside the cyclic total and how many requests per second fit in its budget.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cantools

from hevhil import console
from hevhil.config.paths import default_dbc_path
from hevhil.errors import DbcError
from hevhil.protocol.uds.catalog import PHYSICAL_REQUEST_ID, RESPONSE_ID

BUDGET = 0.40  # the share of the bus the cyclic frames may take, worst case
DIAGNOSTIC_BUDGET = 0.03  # the diagnostic traffic's own share beside them (UDS_RATE fits)
UDS_RATE = 50.0  # requests/s: a tester polling live values at 50 Hz

log = logging.getLogger(__name__)
_STUFFABLE_HEADER_BITS = {False: 34, True: 54}  # SOF..CRC without data, by is_extended
_UNSTUFFED_TAIL_BITS = 13  # CRC delimiter, ACK slot + delimiter, EOF (7), interframe space (3)


class BusLoadError(DbcError):
    """The DBC cannot be rated: a CAN FD frame, a bad DLC or no bitrate."""


@dataclass(frozen=True)
class FrameLoad:
    """One cyclic message's share of the bus."""

    name: str
    frame_id: int
    dlc: int
    bits: int
    cycle_time_ms: int

    @property
    def bits_per_s(self) -> float:
        return self.bits * 1000.0 / self.cycle_time_ms


@dataclass(frozen=True)
class BusLoad:
    """The cyclic messages of a DBC at one bitrate; messages without a cycle time listed apart."""

    bitrate: int
    frames: tuple[FrameLoad, ...]
    unscheduled: tuple[str, ...]

    @property
    def bits_per_s(self) -> float:
        return sum(frame.bits_per_s for frame in self.frames)

    @property
    def load(self) -> float:
        """Fraction of the bitrate the cyclic messages take in the worst case (0.4 = 40%)."""
        return self.bits_per_s / self.bitrate


@dataclass(frozen=True)
class EventLoad:
    """Frames sent on events, budgeted at a rate (diagnostic requests and answers)."""

    name: str
    frame_id: int
    bits: int
    frames_per_s: float

    @property
    def bits_per_s(self) -> float:
        return self.bits * self.frames_per_s


def diagnostic_load(requests_per_s: float = UDS_RATE) -> tuple[EventLoad, ...]:
    """A tester's single-frame requests and the ECU's single-frame answers (8 bytes each)."""
    bits = frame_bits_worst_case(8)
    return (EventLoad("UDS request", PHYSICAL_REQUEST_ID, bits, requests_per_s),
            EventLoad("UDS answer", RESPONSE_ID, bits, requests_per_s))


def diagnostic_headroom(result: BusLoad, budget: float = DIAGNOSTIC_BUDGET) -> int:
    """Single-frame UDS requests per second that fit in the diagnostic budget."""
    per_request = sum(event.bits for event in diagnostic_load(1.0))
    return max(0, int(budget * result.bitrate // per_request))


def frame_bits_worst_case(dlc: int, extended: bool = False) -> int:
    """Bits a classical CAN data frame of `dlc` bytes takes on the wire, worst-case stuffed."""
    if not 0 <= dlc <= 8:
        raise BusLoadError(f"classical CAN carries 0 to 8 data bytes, but got DLC {dlc}")
    stuffable = _STUFFABLE_HEADER_BITS[extended] + 8 * dlc
    return stuffable + _UNSTUFFED_TAIL_BITS + (stuffable - 1) // 4


def dbc_bitrate(db: cantools.database.Database) -> int | None:
    """The bitrate the DBC declares in its `Baudrate` attribute, or None."""
    attributes = db.dbc.attributes if db.dbc is not None else {}
    if "Baudrate" not in attributes:
        return None
    return int(attributes["Baudrate"].value)


def bus_load(db: cantools.database.Database, bitrate: int | None = None) -> BusLoad:
    """Worst-case load of every message with a GenMsgCycleTime, at `bitrate` or the DBC's own."""
    bitrate = bitrate if bitrate is not None else dbc_bitrate(db)
    if bitrate is None or bitrate <= 0:
        raise BusLoadError(
            f"need a positive bitrate: pass one or set the DBC's Baudrate attribute, got {bitrate}"
        )
    frames: list[FrameLoad] = []
    unscheduled: list[str] = []
    for message in db.messages:
        if message.is_fd:
            raise BusLoadError(
                f'message "{message.name}" is CAN FD; this bound is for classical CAN only'
            )
        if not message.cycle_time:
            unscheduled.append(message.name)
            continue
        bits = frame_bits_worst_case(message.length, message.is_extended_frame)
        frames.append(FrameLoad(message.name, message.frame_id, message.length, bits,
                                message.cycle_time))
    return BusLoad(bitrate, tuple(frames), tuple(unscheduled))


def render(result: BusLoad, uds_rate: float = UDS_RATE) -> str:
    """A plain-text table of `result`, one line per message and a total; then the diagnostic
    traffic at `uds_rate` requests/s, the total with it, and what fits in the budget."""
    lines = [f"{'message':<20} {'id':>5} {'dlc':>3} {'bits':>4} {'cycle':>8} {'load':>7}"]
    for frame in result.frames:
        share = frame.bits_per_s / result.bitrate
        lines.append(f"{frame.name:<20} 0x{frame.frame_id:03X} {frame.dlc:>3} {frame.bits:>4} "
                     f"{frame.cycle_time_ms:>5} ms {share:>7.2%}")
    lines.append(f"{'total':<20} at {result.bitrate} bit/s, worst-case stuffing: {result.load:.2%}")
    if result.unscheduled:
        lines.append(f"not counted (no GenMsgCycleTime): {', '.join(result.unscheduled)}")
    events = diagnostic_load(uds_rate)
    for event in events:
        lines.append(f"{event.name:<20} 0x{event.frame_id:03X} {8:>3} {event.bits:>4} "
                     f"{event.frames_per_s:>5g}/s {event.bits_per_s / result.bitrate:>7.2%}")
    uds = sum(event.bits_per_s for event in events) / result.bitrate
    lines.append(f"{'UDS':<20} at {uds_rate:g} requests/s: {uds:.2%} of its own "
                 f"{DIAGNOSTIC_BUDGET:.0%} budget (room for {diagnostic_headroom(result)} "
                 f"requests/s); cyclic {result.load:.2%} of {BUDGET:.0%}; both "
                 f"{result.load + uds:.2%}")
    return "\n".join(lines)


def add_busload_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dbc", nargs="?", type=Path, default=default_dbc_path(),
                        help="DBC file (default: the shipped one, %(default)s)")
    parser.add_argument("--bitrate", type=int, help="bit/s (default: the DBC's Baudrate)")
    parser.add_argument("--uds-rate", type=float, default=UDS_RATE, metavar="R",
                        help="diagnostic requests/s to budget (default: %(default)g)")


def run_busload(args: argparse.Namespace) -> int:
    """`hevhil busload`: the table; a DBC that cannot be read or rated is one BusLoadError."""
    try:
        db = cantools.database.load_file(args.dbc)
    except (OSError, cantools.database.UnsupportedDatabaseFormatError) as error:
        raise BusLoadError(f"{args.dbc}: {error}") from None
    if not isinstance(db, cantools.database.can.Database):
        raise BusLoadError(f"{args.dbc}: not a CAN database")
    try:
        print(render(bus_load(db, args.bitrate), args.uds_rate))
    except BusLoadError as error:
        raise BusLoadError(f"{args.dbc}: {error}") from None
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m hevhil.tools.busload`, the same as `hevhil busload`."""
    parser = argparse.ArgumentParser(prog="python -m hevhil.tools.busload",
                                     description=__doc__.splitlines()[0])
    add_busload_arguments(parser)
    console.add_verbosity_arguments(parser)
    args = parser.parse_args(argv)
    console.setup("hevhil.tools.busload", console.verbosity(args))
    try:
        return run_busload(args)
    except BusLoadError as error:
        log.error("%s", error)
        return 2


if __name__ == "__main__":
    sys.exit(main())
