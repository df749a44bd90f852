"""`hevhil replay` on input it cannot use: one line naming what and where, status 2, before any
node starts."""

from __future__ import annotations

from pathlib import Path

import can
import pytest
from conftest import Recording

from hevhil.canio.recording import read_log
from hevhil.cli import main as hevhil_main
from hevhil.protocol.dbc import load_dbc


def refused(capsys: pytest.CaptureFixture[str], *argv: object) -> str:
    status = hevhil_main(["replay", *map(str, argv), "-i", "udp_multicast"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2, err
    assert len(err) == 1, err
    return err[0]


def written(path: Path, frames: list[can.Message]) -> Path:
    with can.Logger(path) as writer:
        for msg in frames:
            writer.on_message_received(msg)
    return path


def test_a_log_without_the_other_nodes_frames(recording: Recording, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    ecu = {m.frame_id for m in load_dbc().sent_by("ECU")}
    path = written(tmp_path / "ecu_only.log",
                   [m for m in read_log(recording.log) if m.arbitration_id in ecu])
    assert refused(capsys, path, "--into", "ecu") == \
        f"hevhil: error: {path}: no frames of the PLANT to play into the ECU"


def test_a_log_that_does_not_begin_with_the_run(recording: Recording, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    frames = list(read_log(recording.log))
    path = written(tmp_path / "late.log", frames[len(frames) // 3:])
    line = refused(capsys, path, "--into", "ecu")
    assert line.startswith(f"hevhil: error: {path}: the first PLANT_Speeds has Step ")
    assert line.endswith(", not 0: the log does not begin with the run, and a replay needs "
                         "every step from the first")


def test_a_log_with_a_step_missing(recording: Recording, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    speeds = load_dbc().message("PLANT_Speeds").frame_id
    frames = list(read_log(recording.log))
    gone = [i for i, m in enumerate(frames) if m.arbitration_id == speeds][700]
    path = written(tmp_path / "gap.log", frames[:gone] + frames[gone + 1:])
    assert refused(capsys, path, "--into", "ecu") == (
        f"hevhil: error: {path}: PLANT_Speeds of step 700 missing (the next one has Step "
        f"{701 % 256}): a replay needs every step from the run's first")


def test_a_file_that_is_not_a_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "notes.log"
    path.write_text("these are my notes\n")
    assert refused(capsys, path, "--into", "plant").startswith(
        f"hevhil: error: {path}: line 1: not a frame (")


@pytest.mark.parametrize(("argv", "line"), [
    (["{log}", "--into", "ecu", "--clock", "realtime"],
     "--clock: a replay runs the node on the lockstep clock (its step counter is the replay's)"),
    (["{tmp}/run.trc", "--into", "ecu"],
     "{tmp}/run.trc: unknown log format '.trc' (expected one of .log, .asc, .blf, .mf4)"),
    (["{tmp}/none.mf4", "--into", "ecu"], "{tmp}/none.mf4: no such log file"),
    (["{log}", "--into", "ecu", "--log", "{tmp}/x/replay.log"],
     "{tmp}/x/replay.log: folder {tmp}/x does not exist"),
])
def test_bad_flags_and_files(recording: Recording, tmp_path: Path,
                             capsys: pytest.CaptureFixture[str], argv: list[str],
                             line: str) -> None:
    argv = [a.format(log=recording.log, tmp=tmp_path) for a in argv]
    assert refused(capsys, *argv) == "hevhil: error: " + line.format(tmp=tmp_path)
