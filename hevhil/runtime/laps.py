"""The laps of a long run: one small record per lap of the repeated drive cycle.

A run longer than the drive cycle repeats it (`hevhil.runtime.drive_cycle`); each node books
its laps on its own step count (`steps_per_lap` of its steps, so a lap ends on the same step
in every lap). The loop feeds `Laps`:

- `mode(name, t, v_kmh)` when the drive mode changes, so each lap shows EV -> ... -> HYBRID
  -> EV with the time in the lap and the speed of each change;
- `step(k)` once a step: True when step k ended a lap, and the node then `close`s it with its
  figures (its lateness window, overruns, safe-state entries, events), and the process's
  resident memory, read here.

Each lap is one line on the console and one dict in the summary's `laps`: the records stay
small (an hour is 80 laps of 45 s), so nothing grows with the length of the run but this.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from hevhil.console import plural

MAX_MODES = 40  # mode changes kept per lap (and its last): one that chatters (SAFE, EV) is cut

log = logging.getLogger(__name__)


def rss_kib(status: Path = Path("/proc/self/status")) -> int | None:
    """This process's resident memory (VmRSS) in KiB, or None where the kernel does not say."""
    try:
        for line in status.read_text(encoding="ascii").splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


class Laps:
    """The laps of one node's run: `steps_per_lap` of its steps each, `laps` of them."""

    def __init__(self, node: str, lap_s: float, steps_per_lap: int, laps: int,
                 logger: logging.Logger = log) -> None:
        self.node, self.lap_s, self.steps_per_lap, self.laps = node, lap_s, steps_per_lap, laps
        self.records: list[dict[str, Any]] = []
        self.rss_start_kib = rss_kib()
        self._modes: list[list[Any]] = []
        self._mode: str | None = None
        self._cut = 0  # mode changes of the lap not kept
        self.rss_end_kib: int | None = None
        self._logger = logger

    @property
    def lap(self) -> int:
        """The lap under way, from 0."""
        return len(self.records)

    def mode(self, name: str, t_s: float, v_kmh: float) -> None:
        """The drive mode at run time `t_s`; a change is booked with its time in the lap."""
        if name == self._mode:
            return
        self._mode = name
        change = [round(t_s - self.lap * self.lap_s, 3), name, round(v_kmh, 2)]
        if len(self._modes) < MAX_MODES:
            self._modes.append(change)
        else:  # the lap chatters: keep its first changes and its last
            self._modes[-1] = change
            self._cut += 1

    def step(self, k: int) -> bool:
        """Step k (counted from 1) is done: True if it ended a lap."""
        return k % self.steps_per_lap == 0

    def close(self, t_s: float, **figures: Any) -> dict[str, Any]:
        """End the lap under way at run time `t_s` with the node's `figures`; say it."""
        record = {"lap": self.lap + 1, "t_end_s": round(t_s, 3), "wall_end_s": time.time(),
                  "modes": self._modes, "mode_changes_not_kept": self._cut, **figures,
                  "rss_kib": rss_kib()}
        self.records.append(record)
        self._modes = [] if self._mode is None else [[0.0, self._mode, None]]
        self._cut = 0
        if self.laps > 1:
            self._logger.info("%s", lap_line(record, self.laps))
        return record

    def finish(self) -> None:
        """The loop ended: its resident memory now, before the summary's own arrays."""
        self.rss_end_kib = rss_kib()

    def summary(self) -> dict[str, Any]:
        return {"lap_s": self.lap_s, "laps": self.records, "rss_start_kib": self.rss_start_kib,
                "rss_end_kib": self.rss_end_kib or rss_kib()}


def lap_line(record: dict[str, Any], laps: int) -> str:
    """'lap 3/80 at t=135.000 s: EV 0.0 -> ... -> EV 36.2 s; lateness p99 312 us, ...'"""
    modes = " -> ".join(f"{name} {t:g}" for t, name, _v in record["modes"])
    parts = [f"lap {record['lap']}/{laps} at t={record['t_end_s']:.3f} s: {modes or '-'} s"]
    lateness = record.get("lateness")
    if lateness and lateness.get("steps"):
        parts.append(f"lateness p99 {lateness['lateness_p99_us']:.0f} us, max "
                     f"{lateness['lateness_max_us'] / 1e3:.1f} ms, "
                     f"{plural(lateness['overruns'], 'overrun')}")
    parts.append(f"{plural(record.get('safe_entries', 0), 'safe state')}, "
                 f"{plural(record.get('events', 0), 'event')}")
    if record.get("rss_kib"):
        parts.append(f"RSS {record['rss_kib'] / 1024:.1f} MiB")
    return "; ".join(parts)
