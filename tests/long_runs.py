"""Helpers of the long-run tests: the shipped configuration with a short drive cycle."""

from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHORT = [[0.0, 10.0], [3.0, 22.0], [6.0, 22.0], [10.0, 10.0], [11.0, 10.0]]  # an 11 s lap


def short_config(tmp_path: Path, cycle: list[list[float]] = SHORT) -> Path:
    """The shipped config with another drive cycle (by default an 11 s lap from 10 km/h to
    22 km/h and back: EV -> hybrid -> EV)."""
    folder = tmp_path / "config"
    shutil.copytree(ROOT / "config", folder)
    text = (folder / "scenario.yaml").read_text(encoding="utf-8")
    start = text.index("drive_cycle:")
    end = text.index("\n\n", start)
    points = "".join(f"\n  - [{t}, {v}]" for t, v in cycle)
    (folder / "scenario.yaml").write_text(text[:start] + "drive_cycle:" + points + text[end:],
                                          encoding="utf-8")
    return folder
