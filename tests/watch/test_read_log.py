"""read_log on logs that went bad: a torn tail (a killed writer) ends it with a line saying so;
corruption anywhere else is one LogError naming the file, the place and the frames read."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from hevhil.canio.recording import LogError, read_log

FRAMES = 40


def frames() -> list[can.Message]:
    return [can.Message(arbitration_id=0x0B1, is_extended_id=False, timestamp=1.7e9 + k / 1e3,
                        data=k.to_bytes(2, "little") + b"\x00" * 6) for k in range(FRAMES)]


def written(path: Path, **options: object) -> Path:
    writer = can.Logger(path, **options)
    for msg in frames():
        writer.on_message_received(msg)
    writer.stop()
    return path


def numbers(path: Path) -> list[int]:
    return [int.from_bytes(bytes(m.data[:2]), "little") for m in read_log(path)]


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_a_whole_log_reads_back_every_frame(tmp_path: Path, suffix: str) -> None:
    assert numbers(written(tmp_path / f"run{suffix}")) == list(range(FRAMES))


def test_a_bad_line_in_the_middle_names_the_line_and_the_frames_before(tmp_path: Path) -> None:
    path = written(tmp_path / "run.log")
    lines = path.read_text().splitlines(keepends=True)
    bad = 10
    lines[bad] = lines[bad].replace("0", "Z", 3)
    path.write_text("".join(lines))
    with pytest.raises(LogError) as caught:
        numbers(path)
    text = str(caught.value)
    assert text.startswith(f"{path}: line {bad + 1}: ") and "10 frames read before it" in text
    assert "\n" not in text


def test_a_torn_last_line_is_dropped_and_said(tmp_path: Path,
                                              caplog: pytest.LogCaptureFixture) -> None:
    path = written(tmp_path / "run.log")
    path.write_text(path.read_text() + "(1700000001.000000) vcan0 0B1#01")  # no newline
    caplog.set_level("INFO")
    assert numbers(path) == list(range(FRAMES))
    assert any("cut short" in record.getMessage() for record in caplog.records)


def test_a_corrupt_container_in_the_middle_of_a_blf_names_the_byte(tmp_path: Path) -> None:
    path = written(tmp_path / "run.blf", max_container_size=128)  # several containers
    data = bytearray(path.read_bytes())
    second = data.index(b"LOBJ", data.index(b"LOBJ") + 4)  # the second object's header
    data[second + 40:second + 48] = b"\xff" * 8  # inside its compressed data
    path.write_bytes(bytes(data))
    with pytest.raises(LogError) as caught:
        numbers(path)
    text = str(caught.value)
    assert f"{path}: corrupt at byte " in text and f"of {len(data)}" in text
    assert "frames read before it" in text and "\n" not in text


def test_a_blf_cut_short_in_its_last_container_keeps_what_came_before(tmp_path: Path) -> None:
    path = written(tmp_path / "run.blf", max_container_size=128)
    data = path.read_bytes()
    path.write_bytes(data[:-20])  # the writer was killed inside the last container
    got = numbers(path)
    assert got == list(range(len(got))) and 0 < len(got) < FRAMES
