"""A lockstep run logged to ASAM MDF 4, read outside hevhil with asammdf itself: the frames of
the run's candump log, the DBC attached; and what every reader of logs makes of an .mf4."""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import can
import pytest
from conftest import DURATION_S, Recording

from hevhil.canio.recording import LogError, read_log, sidecar_path
from hevhil.protocol.dbc import load_dbc

asammdf = pytest.importorskip("asammdf")


def by_id(frames: list[tuple[int, bytes]]) -> dict[int, list[bytes]]:
    found: dict[int, list[bytes]] = defaultdict(list)
    for frame_id, data in frames:
        found[frame_id].append(data)
    return found


def asammdf_frames(path: Path) -> list[tuple[int, bytes]]:
    """(ID, payload) of every CAN data frame, read with asammdf alone (ASAM bus logging)."""
    with asammdf.MDF(path) as mdf:
        frames = mdf.get("CAN_DataFrame")
        ids = frames["CAN_DataFrame.ID"] & 0x1FFFFFFF
        sizes = frames["CAN_DataFrame.DataLength"]
        data = frames["CAN_DataFrame.DataBytes"]
        return [(int(i), bytes(d[:n])) for i, n, d in zip(ids, sizes, data, strict=True)]


def test_the_mf4_holds_every_frame_of_the_runs_candump_log(recording: Recording) -> None:
    """The plant's .mf4 and the ECU's .log saw the same run: per message the same payloads in
    the same order, but for the ECU's heartbeats sent before the plant was listening."""
    dbc = load_dbc()
    in_mf4 = by_id(asammdf_frames(recording.mf4))
    in_log = by_id([(m.arbitration_id, bytes(m.data)) for m in can.LogReader(recording.log)])
    assert set(in_mf4) == set(in_log) == {m.frame_id for m in dbc.db.messages}
    for message in dbc.db.messages:
        mf4, text = in_mf4[message.frame_id], in_log[message.frame_id]
        if "PLANT" in message.senders or message.name != "ECU_Heartbeat":
            assert mf4 == text, message.name
        else:  # a lockstep ECU announces itself until the plant starts: the plant heard the last
            assert mf4 and mf4 == text[len(text) - len(mf4):], message.name
    commands = in_mf4[dbc.message("ECU_Command").frame_id]
    assert len(commands) == round(DURATION_S * 1e9 / dbc.control_period_ns)  # every step


def test_the_mf4_carries_the_dbc_and_its_sidecar_says_what_made_it(
        recording: Recording) -> None:
    dbc = load_dbc()
    with asammdf.MDF(recording.mf4) as mdf:
        names = [attachment.file_name for attachment in mdf.attachments]
        assert dbc.path.name in names
    info = sidecar_path(recording.mf4).read_text(encoding="utf-8")
    assert '"format": "ASAM MDF 4 bus logging"' in info and '"role": "plant"' in info


def test_python_cans_reader_gives_the_same_frames_as_asammdf(recording: Recording) -> None:
    ours = [(m.arbitration_id, bytes(m.data)) for m in read_log(recording.mf4)]
    assert ours == asammdf_frames(recording.mf4)


def test_report_from_an_mf4_log(recording: Recording, tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "hevhil.cli", "report", "--from-log",
                           str(recording.mf4), "--config", str(recording.config),
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    table = (tmp_path / "table5.json").read_text(encoding="utf-8")
    assert '"III"' in table and "run.mf4" in table


def test_an_empty_mf4_is_a_recorder_that_never_stopped(tmp_path: Path) -> None:
    path = tmp_path / "killed.mf4"
    path.write_bytes(b"")
    with pytest.raises(LogError, match=r"killed.mf4: empty: .* never did"):
        list(read_log(path))


def test_a_file_that_is_not_mdf_says_so_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "notes.mf4"
    path.write_text("not a measurement file\n" * 20)
    with pytest.raises(LogError) as caught:
        list(read_log(path))
    text = str(caught.value)
    assert text.startswith(f"{path}: not a readable MDF 4 file (") and "\n" not in text


def test_a_corrupt_data_block_names_the_frames_read_before_it(
        recording: Recording, tmp_path: Path) -> None:
    data = bytearray(recording.mf4.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = bytes(64)
    path = tmp_path / "corrupt.mf4"
    path.write_bytes(bytes(data))
    with pytest.raises(LogError) as caught:
        list(read_log(path))
    assert str(caught.value).startswith(f"{path}: ") and "\n" not in str(caught.value)


MISSING = "import sys; sys.modules['asammdf'] = None; from hevhil.cli import main; " \
          "sys.exit(main(sys.argv[1:]))"


@pytest.mark.parametrize("argv", [
    ["run", "--clock", "lockstep", "--log", "{tmp}/run.mf4"],
    ["export", "{log}", "--to", "{tmp}/run.mf4"],
    ["report", "--from-log", "{tmp}/run.mf4"],
])
def test_without_asammdf_an_mf4_is_one_line_naming_the_extra(
        recording: Recording, tmp_path: Path, argv: list[str]) -> None:
    argv = [a.format(tmp=tmp_path, log=recording.log) for a in argv]
    done = subprocess.run([sys.executable, "-c", MISSING, *argv], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        f"hevhil: error: {tmp_path}/run.mf4: ASAM MDF 4 needs asammdf, the mdf extra: "
        "pip install 'hevhil[mdf]'"]
