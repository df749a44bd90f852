"""`hevhil report` writes Table 5 beside the paper's, its JSON, and real PNG figures."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from hevhil.analysis.paper import METRIC_COLUMNS, OBSERVABLE_COLUMNS, PAPER_RATIOS, TABLE5
from hevhil.tools.report import VARIANTS

pytestmark = pytest.mark.slow
DURATION_S = 18.0  # covers every case's slip (about 13.6-14.7 s) and the 3 s after lock-up
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk, after checking the signature."""
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_SIGNATURE and head[12:16] == b"IHDR", f"{path} is not a PNG"
    return struct.unpack(">II", head[16:24])


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report")
    done = subprocess.run([sys.executable, "-m", "hevhil.cli", "report", "--out", str(out),
                           "--duration", str(DURATION_S)],
                          capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-2000:]
    return out


def section(text: str, title: str) -> list[str]:
    """The table lines of one '## title' section of the Markdown."""
    lines = text.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0].splitlines()
    return [line for line in lines if line.startswith("|")]


def test_markdown_table_has_the_three_cases_and_the_papers_columns(report: Path) -> None:
    table = section((report / "table5.md").read_text(), "Table 5")
    for _, title in METRIC_COLUMNS:
        assert f"{title} hevhil" in table[0] and f"{title} paper" in table[0]
    rows = {line.split("|")[1].strip(): line for line in table[2:]}
    assert sorted(rows) == ["I", "II", "III"]
    for case, row in rows.items():
        for key, _ in METRIC_COLUMNS:
            assert f" {TABLE5[case][key]:g} " in row


def test_markdown_has_the_ratios_observables_and_ablations(report: Path) -> None:
    text = (report / "table5.md").read_text()
    ratio_rows = {line.split("|")[1].strip(): line
                  for line in section(text, "Ratios between the cases")[2:]}
    assert sorted(ratio_rows) == ["II/I", "III/II"]
    for name, row in ratio_rows.items():
        for key, _ in METRIC_COLUMNS:
            assert f"/ {PAPER_RATIOS[name][key]:.2f}" in row
    observed = section(text, "The paper's other observables (its Section 4)")
    assert all(title in observed[0] for _, title in OBSERVABLE_COLUMNS)
    assert "/ 89 |" in observed[2] and "/ -98.7 |" in observed[2]  # case I, the paper's text
    runs = {title: [line.split("|")[1].strip() for line in section(text, title)[2:]]
            for title, _, _ in VARIANTS}
    assert runs == {
        "What separates case III from case II": [
            "II", "II + fuzzy-PI engine", "II + GP-SMC motor", "III", "III, GP-SMC at h = 0",
            "III, classical RK4"],
        "Delay compensation (not the paper's), both motor laws alike": [
            "II", "II + delay compensation", "III", "III + delay compensation"],
        "Clutch torque: estimated from Eq. 3 (default) or measured": [
            "II", "II, T_c measured", "III", "III, T_c measured"]}
    after = section(text, "After the lock, and the absolute velocity error")
    assert [line.split("|")[1].strip() for line in after[2:]] == ["I", "II", "III"]


def test_json_holds_ours_beside_the_papers(report: Path) -> None:
    table = json.loads((report / "table5.json").read_text())
    assert sorted(table["cases"]) == ["I", "II", "III"]
    for case, entry in table["cases"].items():
        assert entry["paper"] == TABLE5[case]
        for key, _ in METRIC_COLUMNS:
            assert isinstance(entry["hevhil"][key], float) and entry["hevhil"][key] >= 0
        assert 13.0 < entry["hevhil"]["slip_start_s"] < entry["hevhil"]["slip_end_s"] < DURATION_S
    assert table["ratios"]["paper"] == PAPER_RATIOS
    assert sorted(table["ratios"]["hevhil"]) == ["II/I", "III/II"]
    assert sorted(table["ablations"]) == sorted(run.label for _, _, runs in VARIANTS
                                                for run in runs)
    for label, entry in table["ablations"].items():  # every variant ran through its slip
        assert 13.0 < entry["slip_start_s"] < entry["slip_end_s"] < DURATION_S, label


@pytest.mark.parametrize("name", ["case_I.png", "case_II.png", "case_III.png",
                                  "jerk_all_cases.png"])
def test_figures_are_real_images_of_sensible_size(report: Path, name: str) -> None:
    width, height = png_size(report / name)
    assert 800 <= width <= 3000 and 400 <= height <= 3000
    assert (report / name).stat().st_size > 20_000  # drawn curves, not an empty canvas
