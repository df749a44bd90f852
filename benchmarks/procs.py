"""Child processes of the benchmarks (on `hevhil.supervisor`): the project's modules run with
this checkout on the path, and each child's peak RSS read from the kernel (VmHWM in
/proc/PID/status) while it runs.

Not wait4's ru_maxrss: Linux carries the parent's high-water mark across fork + exec into
the child's ru_maxrss, so every child would report at least this (larger) process's peak.
VmHWM belongs to the child's own address space, made fresh by exec.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from hevhil.supervisor import Child, Group, module_argv

ROOT = Path(__file__).resolve().parents[1]


def child_env() -> dict[str, str]:
    """This checkout first on PYTHONPATH, so `benchmarks` and the nodes import from it."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return env


@dataclass
class Finished:
    returncode: int
    peak_rss_mib: float
    wall_s: float
    output: str


class Children:
    """Benchmark children in one group, their output to log files, their VmHWM sampled."""

    def __init__(self) -> None:
        self.group = Group()
        self.peak_mib: dict[str, float] = {}

    def start(self, name: str, module: str, args: list[str], log: Path) -> Child:
        self.peak_mib[name] = 0.0
        return self.group.start(name, module_argv(module, *args), cwd=ROOT, env=child_env(),
                                log=log)

    def _sample(self) -> None:
        for name, child in self.group.children.items():
            if child.poll() is None:
                self.peak_mib[name] = max(self.peak_mib[name], peak_rss_mib(child.pid))

    def finish(self, timeout_s: float) -> dict[str, Finished]:
        """Wait for all (one failing stops the rest), sampling them; kill what outlives
        `timeout_s`."""
        self.group.watch(timeout_s, on_poll=self._sample)
        self.group.stop()
        return {name: _finished(child, self.peak_mib[name])
                for name, child in self.group.children.items()}


def _finished(child: Child, peak_mib: float) -> Finished:
    code = child.poll()
    ended = child.ended if child.ended is not None else time.monotonic()
    return Finished(-1 if code is None else code, peak_mib, ended - child.started,
                    "\n".join(child.lines))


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


def run_module(module: str, args: list[str], log: Path, timeout_s: float) -> Finished:
    children = Children()
    children.start(module, module, args, log)
    return children.finish(timeout_s)[module]
