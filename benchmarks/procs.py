"""Child processes of the benchmarks (`hevhil.harness.supervisor.Child`): the project's modules run
with this checkout on the path, their output to a log file, and each child's peak RSS read
from the kernel (VmHWM in /proc/PID/status) while it runs.

Not wait4's ru_maxrss: Linux carries the parent's high-water mark across fork + exec into
the child's ru_maxrss, so every child would report at least this (larger) process's peak.
VmHWM belongs to the child's own address space, made fresh by exec.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from hevhil.harness.supervisor import POLL_S, Child, module_argv

ROOT = Path(__file__).resolve().parents[1]

__all__ = ["ROOT", "Child", "Finished", "finish_all", "module_argv", "peak_rss_mib",
           "run_module", "start"]


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """This checkout first on PYTHONPATH, so `benchmarks` and the nodes import from it;
    `extra` on top (e.g. NUMBA_DISABLE_JIT)."""
    env = {**os.environ, **(extra or {})}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return env


@dataclass
class Finished:
    returncode: int
    peak_rss_mib: float
    wall_s: float
    output: str


def start(argv: Sequence[str], log: Path, env: dict[str, str] | None = None) -> Child:
    """`argv` from the checkout, its output to `log` (and kept); `env` added to ours."""
    return Child(log.stem, argv, cwd=ROOT, env=child_env(env), log=log)


def finish_all(children: Sequence[Child], timeout_s: float) -> list[Finished]:
    """Wait for every child, sampling each one's VmHWM meanwhile; kill what outlives
    `timeout_s`."""
    peaks = [0.0] * len(children)
    deadline = time.monotonic() + timeout_s
    while any(child.poll() is None for child in children) and time.monotonic() < deadline:
        for i, child in enumerate(children):
            if child.poll() is None:
                peaks[i] = max(peaks[i], peak_rss_mib(child.pid))
        time.sleep(POLL_S)  # polling child processes, not waiting on a result
    done = []
    for child, peak in zip(children, peaks, strict=True):
        code = child.kill()
        ended = child.ended if child.ended is not None else time.monotonic()
        done.append(Finished(-1 if code is None else code, peak, ended - child.started,
                             "\n".join(child.lines)))
    return done


def peak_rss_mib(pid: int | str = "self") -> float:
    """VmHWM of a live process in MiB (0 once it is gone or where /proc has no such line)."""
    try:
        with open(f"/proc/{pid}/status", encoding="utf-8") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def run_module(module: str, args: list[str], log: Path, timeout_s: float,
               env: dict[str, str] | None = None) -> Finished:
    return finish_all([start(module_argv(module, *args), log, env)], timeout_s)[0]
