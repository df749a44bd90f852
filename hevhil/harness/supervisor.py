"""Child processes, watched: the one supervisor of `hevhil run`, the tests and the benchmarks.

A `Child` is one process (a command, or a Python callable in a fork of this process where a
fresh interpreter would be slow to start) whose stdout and stderr are one stream, read line by
line by a thread: kept in `lines`, passed to an `on_line` callback (the runner relays them),
and waited on with a bound (`wait_for`, `wait_until`). Every wait is bounded; nothing sleeps
to wait for a result. `Group` keeps children in one process group so they stop together:
SIGTERM to the group, SIGKILL to whatever outlives the grace period.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

GRACE_S = 3.0
KILL_WAIT_S = 10.0  # a SIGKILLed child is gone at once; this only bounds the wait for it
POLL_S = 0.02  # polling a child's exit status, not waiting on a result
_FORK = multiprocessing.get_context("fork")


def module_argv(module: str, *args: str) -> list[str]:
    """`python -m module args...` with this interpreter."""
    return [sys.executable, "-m", module, *args]


class Child:
    """One child process and its output, line by line.

    `argv`: a command (exec'd). `target`: a callable run in a fork instead (its exit status
    is what it returns). `group`: the process group to join (0: a new one led by the child).
    `log`: a file that gets every line as well."""

    def __init__(self, name: str, argv: Sequence[str] | None = None, *,
                 target: Callable[..., int | None] | None = None, args: Sequence[Any] = (),
                 cwd: Path | str | None = None, env: Mapping[str, str] | None = None,
                 group: int | None = None, stdin_path: Path | None = None,
                 on_line: Callable[[str], None] | None = None, log: Path | None = None) -> None:
        if (argv is None) == (target is None):
            raise ValueError("give a command (argv) or a callable (target), not both")
        self.name = name
        self.lines: list[str] = []
        self.closed = False
        self.started = time.monotonic()
        self.ended: float | None = None  # when its output closed: it exited (or closed it)
        self._on_line = on_line
        self._log = None if log is None else log.open("w", encoding="utf-8")
        self._changed = threading.Condition()
        self._popen: subprocess.Popen[str] | None = None
        self._fork: Any = None
        if argv is not None:
            with contextlib.ExitStack() as files:
                stdin = None if stdin_path is None else files.enter_context(stdin_path.open())
                self._popen = subprocess.Popen(
                    list(argv), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                    errors="replace", cwd=cwd, env=None if env is None else dict(env),
                    stdin=stdin, process_group=group)
            assert self._popen.stdout is not None
            stream: IO[str] = self._popen.stdout
        else:
            read_fd, write_fd = os.pipe()
            self._fork = _FORK.Process(target=_forked, name=name, daemon=True,
                                       args=(target, tuple(args), write_fd, stdin_path, group))
            self._fork.start()
            os.close(write_fd)
            stream = os.fdopen(read_fd, encoding="utf-8", errors="replace")
        self._reader = threading.Thread(target=self._read, args=(stream,), daemon=True,
                                        name=f"{name} output")
        self._reader.start()

    @property
    def pid(self) -> int:
        return int(self._popen.pid if self._popen is not None else self._fork.pid)

    def _read(self, stream: IO[str]) -> None:
        try:
            for raw in stream:
                line = raw.rstrip("\n")
                with self._changed:
                    self.lines.append(line)
                    self._changed.notify_all()
                if self._log is not None:
                    self._log.write(raw)
                if self._on_line is not None:
                    self._on_line(line)
        finally:
            stream.close()
            if self._log is not None:
                self._log.close()
            with self._changed:
                self.closed, self.ended = True, time.monotonic()
                self._changed.notify_all()

    def poll(self) -> int | None:
        """The exit status, or None while it runs (killed by a signal: minus its number)."""
        if self._popen is not None:
            return self._popen.poll()
        code: int | None = self._fork.exitcode
        return code

    def wait(self, timeout_s: float) -> int:
        """Its exit status once it ended and its output was read; TimeoutError naming it if it
        still runs after `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        if self._popen is not None:
            try:
                self._popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                raise TimeoutError(f"{self.name} still running after {timeout_s:g} s; "
                                   f"last lines: {self.lines[-5:]}") from None
        else:
            self._fork.join(timeout_s)
        code = self.poll()
        if code is None:
            raise TimeoutError(f"{self.name} still running after {timeout_s:g} s; "
                               f"last lines: {self.lines[-5:]}")
        self._reader.join(max(1.0, deadline - time.monotonic()))
        return code

    def wait_until(self, predicate: Callable[[list[str]], bool], timeout_s: float,
                   what: str) -> list[str]:
        """Block until `predicate(lines)` holds (tried on every new line); TimeoutError naming
        `what` after `timeout_s` or once the output ended without it."""
        held = False

        def check() -> bool:  # once per wake-up: the predicate may keep a cursor
            nonlocal held
            held = predicate(self.lines)
            return held or self.closed

        with self._changed:
            self._changed.wait_for(check, timeout_s)
            if not held:
                state = "output ended" if self.closed else f"not within {timeout_s:g} s"
                raise TimeoutError(f"{self.name}: {what}: {state}; last lines: "
                                   f"{self.lines[-8:]}")
            return list(self.lines)

    def wait_for(self, text: str, timeout_s: float) -> str:
        """The first line containing `text` (waiting up to `timeout_s` for it)."""
        lines = self.wait_until(lambda seen: any(text in line for line in seen), timeout_s,
                                f"no {text!r}")
        return next(line for line in lines if text in line)

    def signal(self, signum: int, group: bool = False) -> None:
        """`signum` to the child, or with `group` to the process group it leads."""
        with contextlib.suppress(ProcessLookupError):
            if group:
                os.killpg(self.pid, signum)
            else:
                os.kill(self.pid, signum)

    def stop(self, grace_s: float = GRACE_S, group: bool = False) -> int | None:
        """SIGTERM, then SIGKILL after `grace_s` (with `group`: to the group it leads); its exit
        status (None if it would not die)."""
        if self.poll() is None:
            self.signal(signal.SIGTERM, group)
            with contextlib.suppress(TimeoutError):
                return self.wait(grace_s)
        return self.kill(group)

    def kill(self, group: bool = False) -> int | None:
        """SIGKILL (if it still runs); its exit status once reaped (None if it would not die)."""
        if self.poll() is None:
            self.signal(signal.SIGKILL, group)
        with contextlib.suppress(TimeoutError):
            return self.wait(KILL_WAIT_S)
        return None

    def tail(self, n: int = 15) -> str:
        return "\n".join(self.lines[-n:])


def _forked(target: Callable[..., int | None], args: tuple[Any, ...], out_fd: int,
            stdin_path: Path | None, group: int | None) -> None:
    """In the fork: a process group if asked, stdout and stderr to the pipe, stdin from a
    file, then the entry point."""
    if group is not None:
        os.setpgid(0, group)
    os.dup2(out_fd, 1)
    os.dup2(out_fd, 2)
    os.close(out_fd)
    sys.stdout = open(1, "w", buffering=1, encoding="utf-8", closefd=False)
    sys.stderr = open(2, "w", buffering=1, encoding="utf-8", closefd=False)
    if stdin_path is not None:
        fd = os.open(stdin_path, os.O_RDONLY)
        os.dup2(fd, 0)
        os.close(fd)
        sys.stdin = open(0, encoding="utf-8", closefd=False)
    sys.exit(target(*args) or 0)


class Group:
    """Children in one process group of their own (the first one leads it)."""

    def __init__(self) -> None:
        self.children: dict[str, Child] = {}

    def start(self, name: str, argv: Sequence[str], **options: Any) -> Child:
        group = next(iter(self.children.values())).pid if self.children else 0
        child = Child(name, argv, group=group, **options)
        self.children[name] = child
        return child

    def failed(self, ok: Collection[int] = (0,)) -> tuple[str, int] | None:
        """The first child that exited with a status not in `ok`, with its status."""
        for name, child in self.children.items():
            code = child.poll()
            if code is not None and code not in ok:
                return name, code
        return None

    def done(self, ok: Collection[int] = (0,)) -> bool:
        return all(child.poll() in ok for child in self.children.values())

    def watch(self, timeout_s: float, on_poll: Callable[[], None] = lambda: None,
              ok: Collection[int] = (0,)) -> str:
        """Wait until every child exited with a status in `ok` ('done'), one with another
        ('failed') or `timeout_s` passed ('timeout'), calling `on_poll` at each look."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            on_poll()
            if self.failed(ok) is not None:
                return "failed"
            if self.done(ok):
                return "done"
            time.sleep(POLL_S)  # polling exit statuses, not waiting on a result
        return "timeout"

    def stop(self, grace_s: float = GRACE_S) -> None:
        """SIGTERM to the group, SIGKILL to whatever is left after `grace_s`."""
        if not self.children:
            return
        if any(child.poll() is None for child in self.children.values()):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(next(iter(self.children.values())).pid, signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for child in self.children.values():
            with contextlib.suppress(TimeoutError):
                child.wait(max(0.0, deadline - time.monotonic()))
            child.kill()
