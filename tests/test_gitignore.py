"""What the README's commands write in the checkout is ignored by git; the tracked tree is not."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = ("run.log", "run.log.json", "run.mf4", "run.mf4.json", "signals.mf4", "run.blf",
           "run.asc", "speeds.png", "differ.png", "summary.json", "report/table5.md",
           "report-hil/table5.md", "sweep-robustness/rows.csv", "bench-results/bench.json")
TRACKED = ("README.md", "docs/figures/case_III.png", "sweeps/delay_inertia.yaml",
           "dbc/hev_powertrain.dbc")


def _ignored(paths: tuple[str, ...]) -> set[str]:
    done = subprocess.run(["git", "check-ignore", "--no-index", *paths], cwd=ROOT,
                          capture_output=True, text=True, timeout=30, check=False)
    return set(done.stdout.split())


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(),
                    reason="needs git and a git checkout")
def test_run_outputs_are_ignored_and_the_sources_are_not() -> None:
    assert _ignored(OUTPUTS) == set(OUTPUTS)
    assert _ignored(TRACKED) == set()
