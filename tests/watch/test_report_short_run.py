"""A run or log that ends before the clutch slips: its figures read n/a with the reason beside
them, in the console table and in table5.md; never a bare `nan`."""

from __future__ import annotations

from rich.console import Console

from hevhil.config import load_config
from hevhil.config.paths import default_config_dir
from hevhil.harness.simulate import simulate
from hevhil.protocol.dbc import load_dbc
from hevhil.runtime import metrics
from hevhil.tools.report import CaseResult, markdown
from hevhil.tools.simulate import comparison_table

SHORT_S = 2.0  # the mode transition comes seconds later


def short() -> CaseResult:
    run = simulate(load_config(default_config_dir()), "III", duration_s=SHORT_S)
    return CaseResult("III", metrics.compute(run.trace), run.trace, "short run")


def test_the_console_table_says_why_it_has_no_figures() -> None:
    result = short()
    console = Console(width=120, record=True, color_system=None)
    console.print(comparison_table([{"case": "III", **result.metrics,
                                     "t_end_s": float(result.trace["t"][-1])}]))
    text = console.export_text()
    assert "nan" not in text and "n/a / 1.897" in text
    assert "the clutch never slipped in III's run (it ends at t=2.00 s)" in " ".join(text.split())


def test_table5_md_says_why_it_has_no_figures() -> None:
    text = markdown([short()], load_dbc())
    assert "nan" not in text
    assert "n/a: the clutch never slipped in III's run (it ends at t=2.00 s)" in text
