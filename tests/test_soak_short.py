"""The soak (`python -m benchmarks.soak`) made short: two laps of an 11 s cycle in real time
with a fault plan replayed each lap, the log read end to end, every check the hour-long one
makes that does not depend on the machine's timing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from long_runs import short_config

from benchmarks import soak

pytestmark = pytest.mark.slow
PLAN = """steps:
  - {at: 1.0, for: 0.05, action: drop, message: ECU_Command}
  - {at: 2.0, for: 0.004, action: corrupt, message: ECU_Command, what: crc}
  - {at: 5.0, for: 0.05, action: drop, message: PLANT_Speeds}
"""


def test_a_short_soak_accounts_for_every_frame_step_and_counter(tmp_path: Path) -> None:
    plan = tmp_path / "plan.yaml"
    plan.write_text(PLAN, encoding="utf-8")
    out = tmp_path / "soak"
    soak.main(["--laps", "2", "--config", str(short_config(tmp_path)), "--faults", str(plan),
               "--out", str(out), "--no-baseline"])
    report = json.loads((out / "soak.json").read_text())
    held = soak.held(report)
    for check in ("exit status 0 or 3", "every frame explained", "log matches both nodes",
                  "PLANT_Speeds Step exact", "plant alive counters clean",
                  "ECU alive counters clean", "ECU step count = plant's",
                  "every unanswered step explained"):
        assert held[check], (check, report["frames"], report["counters"])
    assert [lap["lap"] for lap in report["laps"]] == [1, 2]
    dropped = {r["message"]: r["dropped_by_plan"] for r in report["frames"]}
    assert dropped["ECU_Command"] >= 2 * 24 and dropped["PLANT_Speeds"] >= 2 * 24  # each lap
    memory = report["memory"]
    assert all(m["start_kib"] and m["end_kib"] for m in memory.values())
    assert (out / "soak.md").read_text().startswith("# Soak: ")
