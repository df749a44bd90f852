"""The diagnostics tables (docs/diagnostics.md, linked from the README) name the DIDs and DTCs
the ECU has, and no others."""

from __future__ import annotations

import re
from pathlib import Path

from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds.catalog import build_catalog
from hevhil.protocol.uds.dtcs import dtc_table

README = Path(__file__).resolve().parents[2] / "docs" / "diagnostics.md"


def _section() -> str:
    return README.read_text(encoding="utf-8")


def test_the_did_table_lists_every_did_with_its_name_and_access() -> None:
    rows = re.findall(r"^\| ([0-9A-F]{4}) \| `([\w.]+)` \| ([^|]+) \|[^|]*\| (\w[\w ]*) \|",
                      _section(), re.M)
    dids = build_catalog(load_dbc()).dids
    assert {int(n, 16): name for n, name, _, _ in rows} == {n: d.name for n, d in dids.items()}
    for number, _, coding, access in rows:
        did = dids[int(number, 16)]
        assert coding.split()[0] in ("ascii", f"{did.coding}{8 * did.length}")
        assert (access == "write") == did.writable


def test_the_dtc_table_lists_every_code() -> None:
    section = _section()
    for dtc in dtc_table(load_dbc()):
        base, ftb = dtc.text.split("-")
        assert re.search(rf"^\| {base}-[-, 0-9A-F]*\b{ftb}\b", section, re.M), dtc.text
