"""A log damaged in the middle, as every reader of logs meets it (`hevhil report --from-log`,
the log check of a soak, both through `read_log`): it says where and how much was read, and
never stops silently, for .log, .asc and .blf."""

from __future__ import annotations

from pathlib import Path

import can
import pytest
from traffic import TICK_NS, frames

from hevhil.analysis.logcheck import check_log
from hevhil.canio.recording import LogError, read_log
from hevhil.cli import main as hevhil_main
from hevhil.protocol.dbc import load_dbc

DBC = load_dbc()
T0_S = 1_700_000_000.0
TICKS = 500  # 1 s of every message


def recorded(path: Path, **options: object) -> Path:
    """1 s of real DBC traffic written with python-can's writer for the extension."""
    writer = can.Logger(path, **options)
    for k, msg in frames(DBC, TICKS):
        msg.timestamp = T0_S + k * TICK_NS / 1e9
        writer.on_message_received(msg)
    writer.stop()
    return path


def damage_line(path: Path, number: int, how) -> None:  # noqa: ANN001
    lines = path.read_text().splitlines(keepends=True)
    lines[number - 1] = how(lines[number - 1])
    path.write_text("".join(lines))


def report(path: Path, out: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    status = hevhil_main(["report", "--from-log", str(path), "--out", str(out)])
    return status, capsys.readouterr().err


def test_a_log_line_that_is_no_frame_stops_the_report_with_the_line_and_the_frames_read(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = recorded(tmp_path / "run.log")
    damage_line(path, 700, lambda line: line.replace("#", "!"))
    status, err = report(path, tmp_path / "out", capsys)
    assert status == 2
    assert err.strip().splitlines() == [
        f"hevhil: error: {path}: line 700: not a frame (not enough values to unpack (expected "
        "2, got 1)); 699 frames read before it"]


def test_an_asc_line_damaged_past_recognition_is_said_and_the_rest_is_read(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = recorded(tmp_path / "run.asc")
    damage_line(path, 700, lambda line: "@@" + line[2:])  # python-can would pass over it
    status, err = report(path, tmp_path / "out", capsys)
    assert status == 0, err
    total = sum(1 for _ in frames(DBC, TICKS))
    damaged = path.read_text().splitlines()[699].strip()
    assert [line for line in err.splitlines() if "no frame skipped" in line] == [
        f"hevhil report: {path}: 1 line(s) that are no frame skipped, the first at line 700 "
        f"({repr(damaged)[:40]}); {total - 1} frames read"]


def test_a_blf_container_damaged_in_the_middle_names_the_byte_and_the_frames_read(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = recorded(tmp_path / "run.blf", max_container_size=4096)  # many containers
    data = bytearray(path.read_bytes())
    middle = data.index(b"LOBJ", len(data) // 2)
    data[middle + 40:middle + 48] = b"\xff" * 8  # inside its compressed data
    path.write_bytes(bytes(data))
    status, err = report(path, tmp_path / "out", capsys)
    assert status == 2
    (line,) = err.strip().splitlines()
    assert line.startswith(f"hevhil: error: {path}: corrupt at byte ") and \
        f" of {len(data)} (" in line and "frames read before it" in line
    read = int(line.rsplit("; ", 1)[1].split()[0])
    assert 0 < read < sum(1 for _ in frames(DBC, TICKS))


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_the_log_check_reads_a_whole_log_end_to_end(tmp_path: Path, suffix: str) -> None:
    path = recorded(tmp_path / f"run{suffix}")
    checked = check_log(path, DBC).summary()
    assert checked["frames"] == sum(1 for _ in read_log(path)) == sum(1 for _ in frames(DBC,
                                                                                    TICKS))
    assert checked["PLANT_Speeds_step"]["steps"] == TICKS and \
        checked["PLANT_Speeds_step"]["gaps"] == 0


def test_the_log_check_stops_at_a_damaged_line_saying_where(tmp_path: Path) -> None:
    path = recorded(tmp_path / "run.log")
    damage_line(path, 10, lambda line: line.replace("#", "!"))
    with pytest.raises(LogError, match=r"line 10: not a frame .*; 9 frames read before it"):
        check_log(path, DBC)
