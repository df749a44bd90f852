"""Runs on this host that told where their bus is, and watch tools that say why they hear nothing.

`hevhil run` without bus flags takes a udp_multicast port of its own, so a `hevhil dump` or
`hevhil monitor` on python-can's default port would hear nothing. A run therefore announces
itself (`announced`): one small JSON file per run in `runs_dir()` (HEVHIL_RUNS_DIR, else
$XDG_RUNTIME_DIR/hevhil-runs, else /tmp/hevhil-runs-UID), removed when it ends; a file whose
process is gone is ignored and removed by whoever finds it.

A watch tool given no bus flags (and no CAN_INTERFACE / CAN_CHANNEL) follows the one run
announced (`follow_announced`); with none or several it stays on the default bus. Either way
`Silence` says once, after QUIET_S of nothing, what it listens on and what to check.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shlex
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import can

from hevhil.canio import bus as hbus

ENVIRONMENT = "HEVHIL_RUNS_DIR"
QUIET_S = 2.0
ANNOUNCE_POLL_S = 0.05
BUS_DESTS = ("interface", "channel", "bitrate", "bus_kwargs")

log = logging.getLogger(__name__)


def runs_dir() -> Path:
    """Where runs announce themselves (not created here)."""
    if os.environ.get(ENVIRONMENT):
        return Path(os.environ[ENVIRONMENT])
    if os.environ.get("XDG_RUNTIME_DIR"):
        return Path(os.environ["XDG_RUNTIME_DIR"]) / "hevhil-runs"
    return Path(tempfile.gettempdir()) / f"hevhil-runs-{os.getuid()}"


def bus_given(args: argparse.Namespace) -> bool:
    """Whether the bus was asked for by a flag or CAN_INTERFACE / CAN_CHANNEL."""
    return any(getattr(args, d, None) for d in ("interface", "channel", "bus_kwargs")) or \
        bool(os.environ.get("CAN_INTERFACE") or os.environ.get("CAN_CHANNEL"))


def watch_flags(args: argparse.Namespace, port: int | None = None) -> list[str]:
    """The bus flags a watch tool needs to hear the bus `args` (and `port`) resolve to."""
    flags: list[str] = []
    for dest, flag in (("interface", "--interface"), ("channel", "--channel"),
                       ("bitrate", "--bitrate")):
        value = getattr(args, dest, None)
        if value is not None:
            flags += [flag, str(value)]
    kwargs = dict(getattr(args, "bus_kwargs", None) or {})
    if port is not None:
        kwargs["port"] = port
    if kwargs:
        flags += ["--bus-kwargs", *(f"{k}={v}" for k, v in kwargs.items())]
    return flags


def command(tool: str, flags: list[str], *extra: str) -> str:
    """A copy-paste-safe `hevhil TOOL FLAGS...` line."""
    return shlex.join(["hevhil", tool, *flags, *extra])


def _key(config: dict[str, Any]) -> tuple[str, str, Any]:
    return str(config.get("interface")), str(config.get("channel")), config.get("port")


@contextmanager
def announced(args: argparse.Namespace, port: int | None) -> Iterator[Path | None]:
    """This run's announcement, for as long as the block runs (None: it could not be written,
    which only costs the watch tools their hint)."""
    config = hbus.resolve(args)
    if port is not None:
        config["port"] = port
    record = {"pid": os.getpid(), "bus": list(_key(config)), "flags": watch_flags(args, port)}
    path: Path | None = runs_dir() / f"{os.getpid()}.json"
    try:
        assert path is not None
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        path.write_text(json.dumps(record), encoding="utf-8")
    except OSError as exc:
        log.debug("cannot announce this run in %s: %s", runs_dir(), exc)
        path = None
    try:
        yield path
    finally:
        if path is not None:
            path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def announced_runs() -> list[dict[str, Any]]:
    """The runs announced on this host whose process is alive, oldest first."""
    found = []
    try:
        paths = sorted(runs_dir().glob("*.json"), key=lambda p: p.stat().st_mtime)
    except OSError:
        return []
    for path in paths:
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
            pid = int(record["pid"])
        except (OSError, ValueError, KeyError, TypeError):
            continue  # being written, or removed meanwhile
        if _alive(pid):
            found.append(record)
        else:
            path.unlink(missing_ok=True)
    return found


def follow_announced(args: argparse.Namespace, tool: str, wait_s: float = 0.0) -> None:
    """No bus asked for and exactly one run announced: take its bus flags into `args`. With
    `wait_s`, a tool started before the run (an injector armed first) waits that long for
    one to be announced."""
    if bus_given(args):
        return
    runs = announced_runs()
    if not runs and wait_s > 0:
        log.info("no run announced on this host yet; waiting up to %g s for one", wait_s)
        deadline = time.monotonic() + wait_s
        while not runs and time.monotonic() < deadline:
            time.sleep(ANNOUNCE_POLL_S)  # a file appearing: no event to wait on portably
            runs = announced_runs()
    if len(runs) != 1:
        return
    flags = runs[0]["flags"]
    parser = argparse.ArgumentParser(add_help=False)
    hbus.add_bus_arguments(parser)
    given, _ = parser.parse_known_args(flags)
    for dest in BUS_DESTS:
        if getattr(given, dest, None) is not None:
            setattr(args, dest, getattr(given, dest))
    log.info("following the run of pid %s (%s); for another bus give its flags",
             runs[0]["pid"], " ".join(flags) or "the default bus")


class Silence(can.Listener):
    """Says once, after `after_s` without a frame, what a tool listens on and what to check.

    A python-can listener (frames from a Notifier) that also takes `heard()` from a tool's own
    receive loop; `start()` arms it, `stop()` disarms it."""

    def __init__(self, tool: str, args: argparse.Namespace, description: str,
                 after_s: float = QUIET_S, say: Callable[[str], None] | None = None) -> None:
        self.tool, self.args, self.description, self.after_s = tool, args, description, after_s
        self.say = say or (lambda line: log.warning("%s", line))
        self._heard = threading.Event()
        self._done = False
        self._thread: threading.Thread | None = None

    def on_message_received(self, msg: can.Message) -> None:
        self._heard.set()

    def heard(self) -> None:
        self._heard.set()

    def start(self) -> Silence:
        self._thread = threading.Thread(target=self._wait, name="silence", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._done = True
        self._heard.set()

    def join(self, timeout_s: float) -> bool:
        """Wait for the timer to end (told or not); whether it did within `timeout_s`."""
        if self._thread is not None:
            self._thread.join(timeout_s)
        return self._thread is None or not self._thread.is_alive()

    def _wait(self) -> None:
        if not self._heard.wait(self.after_s) and not self._done:
            self.say(self.line())

    def elsewhere(self) -> str | None:
        """'a run is on another bus: hevhil TOOL FLAGS', or None when no run is."""
        ours = _key(hbus.resolve(self.args))
        others = [r for r in announced_runs() if tuple(r.get("bus", ())) != ours]
        if not others:
            return None
        return "a run is on another bus: " + " or ".join(command(self.tool, r["flags"])
                                                          for r in others)

    def line(self) -> str:
        """The one line: the bus listened on, and the runs on other buses or what to try."""
        ours = _key(hbus.resolve(self.args))
        head = f"nothing heard on {self.description} for {self.after_s:g} s"
        other = self.elsewhere()
        if other:
            return f"{head}; {other}"
        if any(tuple(r.get("bus", ())) == ours for r in announced_runs()):
            return f"{head}; a run is announced on this bus but sends nothing (starting? stopped?)"
        return (f"{head}; no hevhil run on this host told its bus: start one (hevhil run), or "
                "give the bus of yours (--bus-kwargs port=N, as hevhil run prints it)")
