"""`hevhil export LOG --to OUT [--decode]`: a frame log in another format, or its signals as
MDF 4 channels that a measurement tool shows by name.

- Without --decode: every frame of LOG (.log, .asc, .blf or .mf4, read by `read_log`) through
  python-can's writer for OUT's extension (`can.Logger`); an .mf4 gets the DBC attached and its
  time zero at the first frame (`hevhil.canio.mdf.Mf4Writer`), so a tool's time axis starts at
  0 s.
- With --decode (OUT an .mf4): the frames as MDF bus logging first, then asammdf's bus-logging
  extraction with the DBC (`MDF.extract_bus_logging`): one channel group per DBC message, one
  channel per signal with the DBC's unit, comment, scaling (a linear conversion of the raw
  counts) and value table (a value-to-text conversion: DriveMode reads CLUTCH_SLIP), named by
  the signal (asammdf's display names add MESSAGE.SIGNAL). That file holds the signals only;
  the frames stay in LOG.

OUT.json is LOG.json (when there is one) with the new format and `exported_from`, so the run's
case and configuration go along. Bad input is one line: an unknown format, a missing extra, a
log that is not one (where it went bad), a log without frames.
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from hevhil.canio import mdf
from hevhil.canio.recording import (
    FORMATS,
    check_format,
    check_log_path,
    read_log,
    sidecar_path,
    write_sidecar,
)
from hevhil.console import plural
from hevhil.errors import LogError
from hevhil.protocol.dbc import Dbc, load_dbc

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Exported:
    """What an export wrote: frames read, and for --decode the messages and signals."""

    frames: int
    messages: int = 0
    signals: int = 0


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path, metavar="LOG", help="the log to convert "
                        f"({', '.join(FORMATS)})")
    parser.add_argument("--to", type=Path, metavar="OUT", required=True,
                        help="the file to write, in the format of its extension")
    parser.add_argument("--decode", action="store_true",
                        help="write the DBC's physical signals as MDF 4 channels (OUT an .mf4)")
    parser.add_argument("--dbc", type=Path, metavar="FILE",
                        help="DBC to attach and decode with (default: the shipped one)")


def run_export(args: argparse.Namespace) -> int:
    source, target = check_format(args.log), check_log_path(args.to)
    if not source.is_file():
        raise LogError(f"{source}: no such log file")
    if target.resolve() == source.resolve():
        raise LogError(f"{target}: --to names the log being read")
    if args.decode and target.suffix.lower() != mdf.SUFFIX:
        raise LogError(f"{target}: --decode writes MDF 4 channels: --to must end in "
                       f"{mdf.SUFFIX}")
    dbc = load_dbc(args.dbc)
    done = export(source, target, dbc, decode=args.decode)
    _copy_sidecar(source, target, decode=args.decode, dbc=dbc)
    size = target.stat().st_size
    what = (f"{plural(done.messages, 'message')}, {plural(done.signals, 'signal')} decoded "
            f"with {dbc.path.name}"
            if args.decode else FORMATS[target.suffix.lower()])
    log.info("%s: %s -> %s: %s (%s)", source, plural(done.frames, "frame"), target, what,
             _size(size))
    return 0


def export(source: Path, target: Path, dbc: Dbc, decode: bool = False) -> Exported:
    """Write the frames of `source` to `target` (see the module docstring)."""
    if not decode:
        return Exported(_write_frames(source, target, dbc))
    with tempfile.TemporaryDirectory(prefix="hevhil-export-", dir=target.parent) as folder:
        raw = Path(folder) / f"frames{mdf.SUFFIX}"
        frames = _write_frames(source, raw, dbc)
        messages, signals = _decode(raw, dbc, target)
    return Exported(frames, messages, signals)


def _write_frames(source: Path, target: Path, dbc: Dbc) -> int:
    writer: can.io.generic.MessageWriter | None = None
    frames = 0
    try:
        for msg in read_log(source):
            if writer is None:
                writer = _writer(target, dbc, msg.timestamp)
            writer.on_message_received(msg)
            frames += 1
    finally:
        if writer is not None:
            writer.stop()
    if not frames:
        raise LogError(f"{source}: no frames to export")
    return frames


def _writer(target: Path, dbc: Dbc, start: float) -> can.io.generic.MessageWriter:
    if target.suffix.lower() == mdf.SUFFIX:
        return mdf.Mf4Writer(target, database=dbc.path, start=start)
    return can.Logger(target)


def _decode(raw: Path, dbc: Dbc, target: Path) -> tuple[int, int]:
    """asammdf's extraction of `raw`'s frames into signals, saved to `target`:
    (messages, signals) found."""
    from asammdf import MDF

    with MDF(raw) as frames:
        signals = frames.extract_bus_logging({"CAN": [(dbc.path, 0)]})
        unknown = frames.last_call_info.get("CAN", {}).get("unknown_ids") or ()
        try:
            groups = [g for g in signals.groups if g.channel_group.cycles_nr]
            n_signals = sum(1 for g in groups for c in g.channels if c.name != "time")
            signals.save(target, overwrite=True)
        finally:
            signals.close()
    if unknown:
        ids = ", ".join(f"0x{frame_id:X}" for frame_id in sorted(unknown))
        log.warning("%s: frames the DBC does not know, not decoded: %s", raw.name, ids)
    return len(groups), n_signals


def _copy_sidecar(source: Path, target: Path, decode: bool, dbc: Dbc) -> None:
    extra: dict[str, Any] = {"exported_from": str(source), "decoded": decode}
    if decode:
        extra["format"] = "ASAM MDF 4 signals, decoded with the DBC"
    try:
        info = json.loads(sidecar_path(source).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        write_sidecar(target, dbc=dbc, role="export", extra=extra)
        return
    info.update({"log": target.name, "format": FORMATS[target.suffix.lower()], **extra})
    sidecar_path(target).write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")


def _size(size: int) -> str:
    return f"{size / 1e6:.1f} MB" if size >= 1e6 else f"{size / 1e3:.0f} kB"
