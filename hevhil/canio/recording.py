"""Record a run's CAN frames to a file (one a killed process still leaves readable but .mf4).

`open_log(path, ...)` takes python-can's writer for the extension (`can.Logger`):

    .log  candump -l text, `(1700000000.123456) vcan0 0B1#0102...`  (CanutilsLogWriter)
    .asc  Vector ASCII                                               (ASCWriter)
    .blf  Vector binary logging format, zlib containers               (BLFWriter)
    .mf4  ASAM MDF 4 bus logging, the DBC attached (the mdf extra)     (MF4Writer, asammdf)

The returned `Recorder` is a python-can Listener: add it to a `can.Notifier` for the frames a
node receives and call `recorder.log(msg)` for the frames it sends (a socketcan bus does not
hand a node its own frames). Its `on_message_received` only queues; one writer thread writes
and flushes to the OS at least every FLUSH_INTERVAL_S, so a SIGKILL loses at most the last
~0.25 s of frames plus a possibly truncated final line or container. What each format
guarantees after a kill:

- .log/.asc: every complete line is a frame; `read_log` drops a truncated last line. The .asc
  lacks its closing "End TriggerBlock", which python-can's ASCReader does not need.
- .blf: every flushed container is readable; the file header keeps its start-up values
  (object count 0), which python-can's BLFReader does not rely on. A container cut short
  at the end of the file is the killed writer's: `read_log` stops there and says so.
- .mf4: nothing. python-can's MF4Writer writes the file when it stops, which a clean end,
  SIGTERM or Ctrl-C does (`hevhil.canio.mdf`); a SIGKILL leaves it empty, and `read_log` says
  so. Record .log or .blf where that matters, and convert with `hevhil export`.

Anything else that cannot be read is a corrupt log: `read_log` raises a LogError naming the
file, where it went bad (line, or byte offset) and how many frames it read before. Lines
python-can's readers pass over silently (an .asc line damaged so it no longer looks like a
frame, an empty line in a .log) are counted and said in one warning line with the first one's
number, unless they are the header, the trigger block or a comment.

Beside the log, `FILE.json` (e.g. `run.log.json`) records what made it: the case, the resolved
configuration, the DBC and its hash, the bus and the program versions. It is written when the
log opens, so a killed run still has it; when the log closes, its "ended" record is added
(`finish_sidecar`: the exit status, whether the run ended in a safe state, its events): a
sidecar without one is a writer that was killed. Flushing hands data to the kernel;
surviving a power cut would need fsync, which we do not pay for at 1.5 kHz.
"""

from __future__ import annotations

import argparse
import copy
import datetime
import json
import logging
import os
import queue
import re
import threading
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, Protocol

import can
import cantools
from can.io.generic import FileIOMessageWriter, MessageWriter

from hevhil import __version__
from hevhil.canio import mdf
from hevhil.config import Config
from hevhil.errors import LogError
from hevhil.protocol.dbc import Dbc

FORMATS = {".log": "candump -l", ".asc": "Vector ASC", ".blf": "Vector BLF",
           mdf.SUFFIX: "ASAM MDF 4 bus logging"}
FLUSH_INTERVAL_S = 0.25
_POLL_S = 0.05

log = logging.getLogger(__name__)


def sidecar_path(path: Path | str) -> Path:
    """Where the JSON description of the log at `path` lives: `path` + '.json'."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def check_format(path: Path | str) -> Path:
    """`path` if its extension is a supported format whose writer and reader are installed,
    else LogError (the .mf4 one names its extra)."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise LogError(f"{path}: unknown log format {path.suffix or '(no extension)'!r} "
                       f"(expected one of {', '.join(FORMATS)})")
    if path.suffix.lower() == mdf.SUFFIX:
        mdf.require(path)
    return path


def check_log_path(path: Path | str) -> Path:
    """`path` if its format can be written (`check_format`) and its folder exists, else
    LogError."""
    path = check_format(path)
    if not path.parent.is_dir():
        raise LogError(f"{path}: folder {path.parent} does not exist")
    return path


class Recorder(can.Listener):
    """Queues frames from any thread; a writer thread writes and flushes them."""

    def __init__(self, path: Path | str, database: Path | str | None = None) -> None:
        self.path = check_log_path(path)
        self.errors = 0
        self.written = 0
        self._queue: queue.SimpleQueue[can.Message | None] = queue.SimpleQueue()
        try:
            # candump -l names an interface; python-can's writer says vcan0 for frames that
            # have none (udp_multicast's). An .mf4 carries the DBC, as a measurement file does.
            attach = database is not None and self.path.suffix.lower() == mdf.SUFFIX
            self._writer = can.Logger(self.path, **({"database": database} if attach else {}))
        except OSError as exc:
            raise LogError(f"{self.path}: cannot write: {exc.strerror or exc}") from None
        self._thread = threading.Thread(target=self._run, name=f"log {self.path.name}",
                                        daemon=True)
        self._stopped = False
        self._thread.start()

    def on_message_received(self, msg: can.Message) -> None:
        self._queue.put(msg)

    def on_error(self, exc: Exception) -> None:
        self.errors += 1  # the bus' problem, not the log's: keep recording

    def log(self, msg: can.Message) -> None:
        """Record a frame this process sent (stamped now if it carries no timestamp)."""
        if not msg.timestamp:
            msg = copy.copy(msg)
            msg.timestamp, msg.is_rx = time.time(), False
        self._queue.put(msg)

    def stop(self) -> None:
        """Write what is queued, close the file (idempotent)."""
        if self._stopped:
            return
        self._stopped = True
        self._queue.put(None)
        self._thread.join()
        self._writer.stop()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def _run(self) -> None:
        last_flush = time.monotonic()
        while True:
            try:
                msg = self._queue.get(timeout=_POLL_S)
            except queue.Empty:
                pass  # nothing came: time to flush, perhaps
            else:
                if msg is None:
                    return
                self._writer.on_message_received(msg)
                self.written += 1
            if time.monotonic() - last_flush >= FLUSH_INTERVAL_S:
                _flush(self._writer)
                last_flush = time.monotonic()


def _flush(writer: MessageWriter) -> None:
    # BLFWriter keeps frames in memory until a 128 KiB container fills (minutes of a quiet
    # bus); its _flush() closes the current container early. Text writers flush their file.
    if isinstance(writer, can.BLFWriter):
        writer._flush()  # noqa: SLF001 - no public way to end a container early
    if isinstance(writer, FileIOMessageWriter):
        writer.file.flush()


def write_sidecar(path: Path | str, *, case: str | None = None, config: Config | None = None,
                  dbc: Dbc | None = None, bus: str | None = None, role: str | None = None,
                  extra: Mapping[str, Any] | None = None) -> Path:
    """Write `path`.json describing the run that made the log at `path`."""
    path = Path(path)
    info: dict[str, Any] = {
        "log": path.name, "format": FORMATS[path.suffix.lower()],
        "started_utc": datetime.datetime.now(datetime.UTC).isoformat(),
        "role": role, "case": case, "bus": bus,
        "program": {"hevhil": __version__, "python-can": can.__version__,
                    "cantools": cantools.__version__, "pid": os.getpid()},
        "flush_interval_s": FLUSH_INTERVAL_S,
    }
    if dbc is not None:
        info["dbc"] = {"path": str(dbc.path), "hash32": f"0x{dbc.hash32:08X}"}
    if config is not None:
        info["config"] = config.as_dict()
        info["config_folder"] = str(config.folder)
    info.update(extra or {})
    target = sidecar_path(path)
    target.write_text(json.dumps(info, indent=2, default=str) + "\n", encoding="utf-8")
    return target


def finish_sidecar(path: Path | str, **ended: Any) -> None:
    """Add how the run ended (`ended`: exit status, safe state, ...) to `path`.json, once the
    log is closed. Written whole to a new file, then renamed over the old one, so a kill in
    between leaves the start-up sidecar, never half of one; a sidecar that cannot be read or
    written is said in one line (the log itself is fine)."""
    target = sidecar_path(path)
    try:
        info = json.loads(target.read_text(encoding="utf-8"))
        info["ended"] = {"ended_utc": datetime.datetime.now(datetime.UTC).isoformat(), **ended}
        partial = target.with_name(target.name + ".partial")
        partial.write_text(json.dumps(info, indent=2, default=str) + "\n", encoding="utf-8")
        partial.replace(target)
    except (OSError, ValueError) as exc:
        log.warning("%s: cannot record how the run ended: %s", target, exc)


def open_log(path: Path | str, **sidecar: Any) -> Recorder:
    """A started Recorder on `path` with its JSON sidecar written (see `write_sidecar`)."""
    dbc = sidecar.get("dbc")
    recorder = Recorder(path, database=None if dbc is None else dbc.path)
    try:
        write_sidecar(recorder.path, **sidecar)
    except OSError as exc:
        recorder.stop()
        raise LogError(f"{sidecar_path(path)}: cannot write: {exc.strerror or exc}") from None
    return recorder


class AddsArguments(Protocol):
    """A parser or an argument group: what takes `add_argument`."""

    def add_argument(self, *names: str, **options: Any) -> argparse.Action: ...


def add_log_argument(parser: AddsArguments) -> None:
    """`--log FILE`, the same for every hevhil process that records."""
    parser.add_argument("--log", metavar="FILE", type=Path,
                        help="record every frame to FILE (.log candump -l, .asc, .blf or .mf4 "
                             "ASAM MDF 4 with the mdf extra, by extension) with a FILE.json "
                             "sidecar")


def read_log(path: Path | str) -> Iterator[can.Message]:
    """The frames of a log, in file order, read as they are needed (an hour's log is not
    held in memory). A record cut short at the very end (a killed writer's) ends it, with a
    line saying so; a record that cannot be read anywhere else is a LogError naming the file,
    the place and the frames read before it; a line python-can's reader passes over that is
    neither a frame nor a header (an .asc frame line damaged past recognition, an empty
    line) is counted and said in one warning line once the log is read."""
    path = check_format(path)
    if not path.is_file():
        raise LogError(f"{path}: no such log file")
    if path.suffix.lower() == ".blf":
        yield from _read_blf(path)
    elif path.suffix.lower() == mdf.SUFFIX:
        yield from mdf.read_mf4(path)
    else:
        yield from _read_text(path)


class _Lines:
    """A text log's lines handed to a python-can reader as a file is (one iterator, however
    often the reader starts a loop over it), read as they are needed, counted for the error's
    line number. A last line without its newline (a killed writer's) is held back and
    dropped. The lines taken since the last frame are kept (`taken`), so the lines a reader
    passed over without a frame can be named."""

    def __init__(self, text: Iterable[str], path: Path) -> None:
        self._lines, self.number, self.path = iter(text), 0, path
        self._next: str | None = next(self._lines, None)
        self.taken: list[tuple[int, str]] = []

    def __iter__(self) -> _Lines:
        return self

    def __next__(self) -> str:
        line = self._next
        if line is None:
            raise StopIteration
        self._next = next(self._lines, None)
        if self._next is None and not line.endswith("\n"):
            log.info("%s: the last line is cut short (a writer stopped mid-line): ignored",
                     self.path)
            self._next = None
            raise StopIteration
        self.number += 1
        self.taken.append((self.number, line))
        return line

    def close(self) -> None:
        pass


# Lines of a log that are no frame and mean none was lost: python-can's ASC header and
# trigger block (the writer's own) and comments.
_NO_FRAME = ("date ", "base ", "internal events logged", "no internal events logged", "//",
             "Begin Triggerblock", "End TriggerBlock")
_NO_FRAME_EVENT = re.compile(r"^\d+\.\d+\s+Start of measurement")


def _passed_over(taken: list[tuple[int, str]], skipped: list[tuple[int, str]]) -> None:
    """Book the lines a reader passed over without a frame, but those that carry none (an
    empty line is booked: no writer of ours writes one, so it may be a frame wiped out)."""
    for number, line in taken:
        text = line.strip()
        if not text.startswith(_NO_FRAME) and not _NO_FRAME_EVENT.match(text):
            skipped.append((number, text))


def _read_text(path: Path) -> Iterator[can.Message]:
    reader = can.CanutilsLogReader if path.suffix.lower() == ".log" else can.ASCReader
    frames, skipped = 0, list[tuple[int, str]]()
    with path.open(encoding="utf-8", errors="replace") as text:
        counted = _Lines(text, path)
        try:
            for msg in reader(counted):  # type: ignore[arg-type]
                _passed_over(counted.taken[:-1], skipped)  # the last line is this frame's
                counted.taken.clear()
                frames += 1
                yield msg
        except (ValueError, IndexError) as exc:
            raise LogError(f"{path}: line {counted.number}: not a frame ({exc}); "
                           f"{frames} frames read before it") from None
        _passed_over(counted.taken, skipped)
    if skipped:
        number, line = skipped[0]
        log.warning("%s: %d line(s) that are no frame skipped, the first at line %d (%.40r); "
                    "%d frames read", path, len(skipped), number, line, frames)


def _read_blf(path: Path) -> Iterator[can.Message]:
    reader = can.BLFReader(path)
    frames = 0
    try:
        for msg in reader:
            frames += 1
            yield msg
    except Exception as exc:  # noqa: BLE001 - python-can raises struct, zlib and value errors
        at, size = reader.file.tell(), path.stat().st_size
        reader.stop()
        if at < size:
            raise LogError(f"{path}: corrupt at byte {at} of {size} ({type(exc).__name__}: "
                           f"{exc}); {frames} frames read before it") from None
        log.info("%s: the last container is cut short (a writer stopped mid-write): "
                 "%d frames read", path, frames)
