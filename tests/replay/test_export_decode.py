"""`hevhil export`: any log to any format frame for frame, and with --decode the DBC's signals
as MDF 4 channels that equal cantools' decode of the same frames (read with asammdf alone)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import Recording

from hevhil.canio.recording import read_log, sidecar_path
from hevhil.cli import main as hevhil_main
from hevhil.protocol.dbc import load_dbc

asammdf = pytest.importorskip("asammdf")


def export(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    status = hevhil_main(["export", *map(str, argv)])
    err = capsys.readouterr().err
    assert status == 0, err
    return err


@pytest.mark.parametrize("suffix", [".mf4", ".blf", ".asc", ".log"])
def test_a_log_converted_keeps_every_frame_and_its_time(
        recording: Recording, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        suffix: str) -> None:
    target = tmp_path / f"run{suffix}"
    export(capsys, recording.log, "--to", target)
    source, out = list(read_log(recording.log)), list(read_log(target))
    assert [(m.arbitration_id, bytes(m.data)) for m in out] == \
        [(m.arbitration_id, bytes(m.data)) for m in source]
    # from the first frame on (python-can's ASC reader gives times from there), to the
    # microsecond the candump text holds
    def times(frames: list) -> np.ndarray:
        return np.array([m.timestamp for m in frames]) - frames[0].timestamp

    assert np.allclose(times(out), times(source), rtol=0, atol=1e-6)
    info = json.loads(sidecar_path(target).read_text(encoding="utf-8"))
    assert info["exported_from"] == str(recording.log) and info["role"] == "ecu"


def test_an_exported_mf4_starts_its_time_axis_at_the_first_frame(
        recording: Recording, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "run.mf4"
    export(capsys, recording.log, "--to", target)
    first = next(iter(read_log(recording.log))).timestamp
    with asammdf.MDF(target) as mdf:
        offsets = mdf.get("CAN_DataFrame").timestamps
        assert offsets[0] == 0.0
        assert mdf.header.start_time.timestamp() == pytest.approx(first, abs=1e-6)


def test_decoded_channels_equal_cantools_decode_of_the_same_frames(
        recording: Recording, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dbc = load_dbc()
    target = tmp_path / "signals.mf4"
    said = export(capsys, recording.mf4, "--to", target, "--decode")
    signals = sum(len(m.signals) for m in dbc.db.messages)
    assert f"{len(dbc.db.messages)} messages, {signals} signals decoded" in said
    frames = list(read_log(recording.mf4))
    with asammdf.MDF(target) as mdf:
        groups = {group.channel_group.acq_name: index for index, group in enumerate(mdf.groups)}
        for message in dbc.db.messages:
            payloads = [bytes(m.data) for m in frames if m.arbitration_id == message.frame_id]
            numbers = [message.decode(p, decode_choices=False) for p in payloads]
            labels = [message.decode(p, decode_choices=True) for p in payloads]
            group = groups[f"CAN0 message ID=0x{message.frame_id:X} EXT=False"]
            for signal in message.signals:
                channel = mdf.get(signal.name, group=group)
                assert channel.unit == (signal.unit or ""), signal.name
                if signal.choices:  # a value-to-text conversion: the DBC's labels
                    assert [s.decode() for s in channel.samples] == \
                        [str(values[signal.name]) for values in labels], signal.name
                    raw = mdf.get(signal.name, group=group, raw=True).samples
                    assert raw.tolist() == [values[signal.name] for values in numbers]
                else:
                    assert channel.samples == pytest.approx(
                        [values[signal.name] for values in numbers], rel=0, abs=1e-9), \
                        signal.name


def test_export_refuses_decoding_to_a_text_log_and_a_log_onto_itself(
        recording: Recording, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert hevhil_main(["export", str(recording.log), "--to", str(tmp_path / "x.log"),
                        "--decode"]) == 2
    assert hevhil_main(["export", str(recording.log), "--to", str(recording.log)]) == 2
    assert hevhil_main(["export", str(tmp_path / "none.blf"), "--to",
                        str(tmp_path / "x.mf4")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [
        f"hevhil: error: {tmp_path}/x.log: --decode writes MDF 4 channels: --to must end in .mf4",
        f"hevhil: error: {recording.log}: --to names the log being read",
        f"hevhil: error: {tmp_path}/none.blf: no such log file"]
