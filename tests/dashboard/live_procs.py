"""The dashboard and lockstep runs as real processes on a udp_multicast port of the test's own;
every wait is bounded and on an event (a line of output, a frame), never a sleep."""

from __future__ import annotations

import queue
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
URL = re.compile(r"serving (http://\S+)")


def bus_flags(port: int) -> list[str]:
    return ["-i", "udp_multicast", "--bus-kwargs", f"port={port}"]


class Lines:
    """A child's stderr, line by line, on a queue (read by a thread of its own)."""

    def __init__(self, stream) -> None:
        self.seen: list[str] = []
        self._queue: queue.Queue[str] = queue.Queue()
        threading.Thread(target=lambda: [self._queue.put(line) for line in stream],
                         daemon=True).start()

    def wait_for(self, pattern: str, timeout_s: float) -> re.Match:
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                line = self._queue.get(timeout=remaining)
            except queue.Empty:
                break
            self.seen.append(line)
            if found := re.search(pattern, line):
                return found
        raise AssertionError(f"no line matching {pattern!r} within {timeout_s} s: {self.seen}")


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(15)


@contextmanager
def dashboard(port: int, *extra: str) -> Iterator[tuple[str, Lines, subprocess.Popen]]:
    """`hevhil dashboard` on bus port `port` and any free TCP port: (url, stderr, process)."""
    proc = subprocess.Popen([sys.executable, "-m", "hevhil.cli", "dashboard", "--port", "0",
                             *bus_flags(port), *extra], cwd=ROOT, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        lines = Lines(proc.stderr)
        url = lines.wait_for(URL.pattern, timeout_s=60).group(1)
        yield url, lines, proc
    finally:
        _stop(proc)
        if proc.stderr is not None:
            proc.stderr.close()


@contextmanager
def lockstep_run(port: int, case: str, duration_s: float) -> Iterator[subprocess.Popen]:
    """`hevhil run --clock lockstep` on bus port `port`, stopped at the end if still running."""
    proc = subprocess.Popen([sys.executable, "-m", "hevhil.cli", "run", "--clock", "lockstep",
                             "--case", case, "--duration", f"{duration_s:g}", *bus_flags(port)],
                            cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        yield proc
    finally:
        _stop(proc)
