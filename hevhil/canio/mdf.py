"""ASAM MDF 4 frame logs (.mf4), through python-can's MF4Writer and MF4Reader (asammdf).

MDF 4 is what the measurement tools read (CANape, INCA, asammdf's GUI, MATLAB): the frames are
stored as ASAM bus logging (the CAN_DataFrame channel group python-can writes), with the DBC
attached when the writer is given one, so asammdf shows the signals by name as it opens the
file. asammdf is the `mdf` extra; without it any .mf4 path is one LogError naming the extra,
raised by `require` before any work starts.

What MDF 4 does not give that the text formats do: python-can's MF4Writer keeps the frames in
asammdf's temporary file and writes the .mf4 when it stops. A recorder stopped cleanly (a
node's end, SIGTERM, Ctrl-C) leaves the whole file; a SIGKILL leaves it empty. Where a kill must
leave the frames, record .log or .blf and convert with `hevhil export`.

`read_mf4` gives the frames back with python-can's MF4Reader (timestamps absolute: the file's
start time plus each record's offset; `channel` the BusChannel number; `is_rx` from Dir), keeps
asammdf's own log lines quiet while it reads, and turns every failure into one LogError saying
what went wrong and how many frames came before it.
"""

from __future__ import annotations

import contextlib
import datetime
import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import can

from hevhil.errors import LogError

SUFFIX = ".mf4"
EXTRA = "pip install 'hevhil[mdf]'"
_ASAMMDF_LOGGER = "asammdf"


def require(path: Path | str) -> None:
    """LogError naming the extra unless asammdf can be imported (python-can's MF4 reader and
    writer need it)."""
    try:
        import asammdf  # noqa: F401 - only whether it is there
    except ImportError:
        raise LogError(f"{path}: ASAM MDF 4 needs asammdf, the mdf extra: {EXTRA}") from None


class Mf4Writer(can.io.MF4Writer):
    """python-can's MF4Writer whose time zero is `start` (seconds since the epoch) rather than
    the moment it opens: a converted log keeps its own time axis (the writer's own zero would
    put the frames of an older log at minus hours or days).

    python-can keeps that zero in two attributes of its writer, set in its constructor; this
    sets both, and `tests/watch/test_mdf.py` checks a converted log starts at 0 s."""

    def __init__(self, file: Path | str, database: Path | str | None = None,
                 start: float | None = None, **kwargs: Any) -> None:
        super().__init__(file, database=database, **kwargs)
        if start is not None:
            zero = datetime.datetime.fromtimestamp(start, datetime.UTC)
            self._mdf.header.start_time = zero
            self._start_time = self.last_timestamp = zero.timestamp()


@contextlib.contextmanager
def _quiet_asammdf() -> Iterator[None]:
    """asammdf logs tracebacks of what it could not read; the LogError says it in one line."""
    logger = logging.getLogger(_ASAMMDF_LOGGER)
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        logger.setLevel(level)


def read_mf4(path: Path) -> Iterator[can.Message]:
    """The frames of an MDF 4 bus logging file, in time order (see the module's docstring)."""
    require(path)
    if path.stat().st_size == 0:
        raise LogError(f"{path}: empty: an .mf4 is written when its recorder stops, and this "
                       "one never did (its process killed?)")
    frames = 0
    # opened here, so a file asammdf refuses is closed all the same (MF4Reader reads it whole)
    with _quiet_asammdf(), path.open("rb") as file:
        try:
            reader = can.io.MF4Reader(file)
        except Exception as exc:  # noqa: BLE001 - asammdf raises its own, value and OS errors
            raise LogError(f"{path}: not a readable MDF 4 file ({_reason(exc)})") from None
        try:
            for msg in reader:
                frames += 1
                yield msg
        except Exception as exc:  # noqa: BLE001 - zlib, struct and asammdf's own errors
            raise LogError(f"{path}: corrupt ({_reason(exc)}); {frames} frames read before "
                           "it") from None
        finally:
            reader.stop()
        if not frames and not _has_bus_logging(path):
            raise LogError(f"{path}: an MDF file without CAN bus logging (no CAN_DataFrame "
                           "channel): a file of decoded signals, as `hevhil export --decode` "
                           "writes, holds no frames")


def _has_bus_logging(path: Path) -> bool:
    from asammdf import MDF

    with MDF(path) as mdf:
        return "CAN_DataFrame" in mdf.channels_db


def _reason(exc: Exception) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
