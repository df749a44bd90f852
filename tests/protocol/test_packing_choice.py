"""benchmarks.packing_choice runs: both packers agree on every message and are timed."""

from __future__ import annotations

from benchmarks import packing_choice
from hevhil.protocol.dbc import load_dbc


def test_the_choice_benchmark_times_both_packers_on_every_message() -> None:
    rows = packing_choice.run(calls=20)
    assert [r["message"] for r in rows] == [m.name for m in load_dbc().db.messages]
    assert all(r[k] > 0 for r in rows for k in r if k.endswith("_us"))
