"""Watching a run by copy and paste: `hevhil run` prints the command with its own port, a
watch tool with no bus flags follows the one run announced, and a silent tool says once what
it listens on and where a run is."""

from __future__ import annotations

import argparse
import os
import re
import shlex
import threading

import can
import pytest
from support.procs import bus_flags, child

from hevhil.canio import bus as hbus
from hevhil.canio import live_runs
from hevhil.canio.bus import free_udp_port
from hevhil.cli import build_parser
from hevhil.cli import main as hevhil_main
from hevhil.harness import runner
from hevhil.protocol.dbc import load_dbc

WAIT_S = 30.0  # bounds only: the lines come within a few seconds


def bus_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    hbus.add_bus_arguments(parser)
    return parser.parse_args(list(argv))


@pytest.fixture()
def runs_dir(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(live_runs.ENVIRONMENT, str(tmp_path))
    for name in ("CAN_INTERFACE", "CAN_CHANNEL"):
        monkeypatch.delenv(name, raising=False)


def test_the_watch_command_hevhil_run_prints_listens_on_its_bus() -> None:
    line = runner.watch_line(bus_args(), 48075)
    monitor = re.search(r"terminal: (hevhil monitor[^(]*?)  \(or: (hevhil dump .*)\)$", line)
    assert monitor, line
    for text in monitor.groups():
        argv = shlex.split(text)[1:]
        args = build_parser().parse_args(argv)
        assert hbus.resolve(args)["port"] == 48075
    assert monitor.group(2).endswith("--count 20")  # bounded output


def test_a_run_without_bus_flags_prints_the_command_with_its_own_port(capsys, runs_dir) -> None:
    assert hevhil_main(["run", "--clock", "lockstep", "--duration", "0.5"]) == 0
    err = capsys.readouterr().err
    port = re.search(r"port=(\d+) .*; port \1 is this run's own", err)
    assert port, err[-2000:]
    assert f"watch it from another terminal: hevhil monitor --bus-kwargs port={port.group(1)}" \
        in err
    assert live_runs.announced_runs() == []  # its announcement went with it


def test_a_watch_tool_without_bus_flags_follows_the_one_announced_run(runs_dir) -> None:
    with live_runs.announced(bus_args(), 48075) as path:
        assert path is not None and path.is_file()
        args = bus_args()
        live_runs.follow_announced(args, "dump")
        assert hbus.resolve(args)["port"] == 48075
        given = bus_args("--bus-kwargs", "port=43113")  # a bus asked for is kept
        live_runs.follow_announced(given, "dump")
        assert hbus.resolve(given)["port"] == 43113
    assert not path.exists()


def test_inject_without_bus_flags_puts_its_plan_on_the_announced_run(runs_dir, tmp_path) -> None:
    port = free_udp_port()
    plan = tmp_path / "flood.yaml"
    plan.write_text("steps:\n  - {at: 0.0, for: 0.1, action: flood, id: 0x123, rate_hz: 1000}\n")
    with live_runs.announced(bus_args("--bus-kwargs", f"port={port}"), port):
        listener, _ = hbus.open_bus(bus_args("--bus-kwargs", f"port={port}"))
        try:
            assert hevhil_main(["inject", "--plan", str(plan)]) == 0
            frame = listener.recv(WAIT_S)
            assert frame is not None and frame.arbitration_id == 0x123
        finally:
            listener.shutdown()


def test_an_armed_inject_started_before_the_run_waits_for_it_then_follows_it(
        runs_dir, tmp_path) -> None:
    port = free_udp_port()
    plan = tmp_path / "flood.yaml"
    plan.write_text("steps:\n  - {at: 0.0, for: 0.1, action: flood, id: 0x123, rate_hz: 1000}\n")
    injector = child("hevhil.cli", "inject", "--plan", str(plan), "--wait-for", "PLANT_Speeds",
                     name="armed inject")
    try:
        injector.wait_for("no run announced on this host yet", WAIT_S)
        with live_runs.announced(bus_args("--bus-kwargs", f"port={port}"), port):
            injector.wait_for(f"port={port}", WAIT_S)  # it follows the run now announced
            bus, _ = hbus.open_bus(bus_args("--bus-kwargs", f"port={port}"))
            try:
                speeds = load_dbc(None).message("PLANT_Speeds").frame_id
                injector.wait_until(lambda seen: any("plan " in line for line in seen),
                                    WAIT_S, "its bus line")
                bus.send(can.Message(arbitration_id=speeds, data=bytes(8),
                                     is_extended_id=False))  # the run's first step, to it
                frame = bus.recv(WAIT_S)
                while frame is not None and frame.arbitration_id != 0x123:
                    frame = bus.recv(WAIT_S)
                assert frame is not None, injector.tail()
            finally:
                bus.shutdown()
        assert injector.wait(WAIT_S) == 0, injector.tail()
    finally:
        injector.kill()


def test_a_dead_runs_announcement_is_ignored_and_removed(runs_dir, tmp_path) -> None:
    stale = tmp_path / "1.json"
    with live_runs.announced(bus_args(), 48075):
        record = next(tmp_path.glob("*.json")).read_text()
    pid = os.getpid()
    dead = child("hevhil.cli", "--version")
    dead.wait(WAIT_S)
    stale.write_text(record.replace(f'"pid": {pid}', f'"pid": {dead.pid}'))
    assert live_runs.announced_runs() == [] and not stale.exists()


def _said(silence: live_runs.Silence) -> list[str]:
    lines: list[str] = []
    told = threading.Event()

    def say(line: str) -> None:
        lines.append(line)
        told.set()

    silence.say = say
    silence.start()
    assert told.wait(WAIT_S)
    return lines


def test_silence_names_the_bus_listened_on_and_the_run_on_another_port(runs_dir) -> None:
    ours = bus_args("--bus-kwargs", "port=43113")
    with live_runs.announced(bus_args(), 48075):
        lines = _said(live_runs.Silence("monitor", ours, "udp_multicast port=43113", 0.01))
    assert lines == ["nothing heard on udp_multicast port=43113 for 0.01 s; a run is on "
                     "another bus: hevhil monitor --bus-kwargs port=48075"]


def test_silence_with_no_run_says_what_to_try(runs_dir) -> None:
    lines = _said(live_runs.Silence("dump", bus_args(), "the bus", 0.01))
    assert len(lines) == 1 and "no hevhil run on this host told its bus" in lines[0]
    assert "hevhil run" in lines[0] and "--bus-kwargs port=N" in lines[0]


def test_a_frame_heard_keeps_it_quiet(runs_dir) -> None:
    silence = live_runs.Silence("dump", bus_args(), "the bus", 0.01,
                                say=lambda line: pytest.fail(line))
    silence.heard()
    silence.start()
    assert silence.join(WAIT_S)


@pytest.mark.parametrize("tool", ["dump", "monitor"])
def test_a_silent_watch_tool_says_once_what_it_listens_on(tool: str) -> None:
    port = hbus.free_udp_port()
    proc = child("hevhil.cli", tool, *bus_flags(port), "--duration", "60", name=tool)
    try:
        line = proc.wait_for("nothing heard on", timeout_s=WAIT_S)
    finally:
        proc.kill()
    assert f"port={port}" in line and "hevhil run" in line
