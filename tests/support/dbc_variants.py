"""The shipped DBC with other cycle times: for what must follow the DBC's control period, or
refuse a DBC it cannot run, in one line."""

from __future__ import annotations

from pathlib import Path

from hevhil.protocol.dbc import load_dbc

SHIPPED = Path(__file__).resolve().parents[2] / "dbc" / "hev_powertrain.dbc"


def with_cycle_times(tmp_path: Path, **ms: int) -> Path:
    """The shipped DBC with other GenMsgCycleTime values, by message name, at tmp_path."""
    dbc = load_dbc(SHIPPED)
    text = SHIPPED.read_text(encoding="utf-8")
    for name, cycle in ms.items():
        frame_id, old = dbc.message(name).frame_id, dbc.cycle_ms[name]
        line = f'BA_ "GenMsgCycleTime" BO_ {frame_id} {old};'
        assert line in text
        text = text.replace(line, f'BA_ "GenMsgCycleTime" BO_ {frame_id} {cycle};')
    path = tmp_path / "other.dbc"
    path.write_text(text, encoding="utf-8")
    return path
