"""Both nodes as processes on a real vcan0, with can-utils around them (run inside .ci/vcan-vm).

One lockstep case III run (module fixture) serves several checks: its metrics against the
in-process run, candump's log of it through `cantools decode`, frames injected with cansend
while it runs, and `hevhil dump` against candump. A second, realtime run takes vcan0 down and
up again mid-run. Lockstep is the clock for every equality here: the VM is emulated (TCG), so
nothing below asserts timing.

The nodes run the same `main()` as `python -m plant_node` / `python -m ecu_node`, with the argv
`hevhil run` gives them (`hevhil.harness.runner.forwarded`), in processes forked from this one
(`hevhil.harness.supervisor.Child` with a target): a fresh interpreter in the guest spends about two
minutes importing cantools from the slow 9p root filesystem, a fork none. `hevhil dump` and
`cantools decode` run the same way (their own CLI entry points). The in-process reference
(`hevhil.harness.simulate.simulate`, what `hevhil simulate --json` prints) runs in a forked process
of its own, alongside the nodes.

HEVHIL_VCAN_SCENARIO_S sets the lockstep run's length (default 4 s; "full": the scenario's
30 s, which the emulated guest takes too long for); the reference runs for the same duration
(`simulate(config, "III", duration_s=D)`), so the equality holds either way.
"""

from __future__ import annotations

import argparse
import json
import os
import runpy
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import pytest
from canutils import (
    VCAN_CHANNEL,
    Candump,
    cansend,
    format_frame,
    parse_candump_log,
    requires_vcan,
)

from hevhil.canio import bus as hbus
from hevhil.cli import build_parser
from hevhil.config import load_config
from hevhil.config.paths import default_config_dir
from hevhil.harness.link import Link
from hevhil.harness.runner import combine, forwarded, private_port
from hevhil.harness.supervisor import Child, module_argv
from hevhil.protocol.codec import Encoder
from hevhil.protocol.dbc import COUNTER, CRC, STEP, Dbc, load_dbc
from hevhil.runtime.node_cli import EXIT_OK, EXIT_SAFE_STATE
from hevhil.runtime.nodes import LoopTiming, jsonable

pytestmark = [pytest.mark.vcan, requires_vcan, pytest.mark.timeout(1500)]

REPO = Path(__file__).resolve().parents[2]
DBC_PATH = REPO / "dbc" / "hev_powertrain.dbc"
WAIT_S = 900.0  # bound on any wait in the guest: a lost frame or a hung node must still fail
# Scenario seconds of the lockstep run: 4 by default ("full": the scenario's whole duration_s).
# The guest runs a lockstep step much slower than the host (see the module docstring).
SCENARIO_S = os.environ.get("HEVHIL_VCAN_SCENARIO_S", "4")
DECODE_STEPS = 1000  # steps of the candump log fed to `cantools decode` (it is slow in the VM)
INJECT_AFTER_STEPS = 1100  # cansend the bad frames once this many steps went by
REALTIME_S = 6.0  # simulated length of the bus-down run
PEER_TIMEOUT_S = 120.0  # a node waits this long for the other (the guest is slow)
MARKER = "7FF#454E44"  # "END", sent after a run: every capture has seen the run once it shows
PLAIN_MARKER = "7FF   [3]  45 4E 44"  # the same in candump's default layout
CONTROL_FRAMES = ("PLANT_Torques", "PLANT_Speeds", "ECU_Command")
SETTINGS = {"plant_node": "plant", "ecu_node": "ecu"}


# -- entry points run in processes forked from this one ---------------------------------------
def _plant_main(argv: list[str]) -> int:
    from plant_node.__main__ import main

    return main(argv)


def _ecu_main(argv: list[str]) -> int:
    from ecu_node.__main__ import main

    return main(argv)


def _hevhil_main(argv: list[str]) -> int:
    from hevhil.cli import main

    return main(argv)


def _cantools_main(argv: list[str]) -> int:
    """`python -m cantools argv...`, in this (forked) process."""
    sys.argv = ["cantools", *argv]
    runpy.run_module("cantools", run_name="__main__", alter_sys=True)
    return 0


def _reference(path: Path, duration_s: float, record_steps: int) -> int:
    """`hevhil simulate --case III --json` for `duration_s`, plus the frames it would send."""
    from hevhil.harness.simulate import simulate

    link = RecordingLink(load_dbc(), record_steps)
    result = simulate(load_config(default_config_dir()), "III", link=link,
                      duration_s=duration_s)
    path.write_text(json.dumps(jsonable({
        "summary": result.summary(), "frames": link.frames,
        "seen_by_ecu": link.seen_by_ecu, "seen_by_plant": link.seen_by_plant})))
    return 0


class RecordingLink(Link):
    """The in-process link, keeping every frame's payload and the first steps' decoded views."""

    def __init__(self, dbc: Dbc, record_steps: int) -> None:
        super().__init__(dbc)
        self.record_steps = record_steps
        self.frames: dict[str, list[str]] = {name: [] for name in CONTROL_FRAMES}
        self.seen_by_ecu: list[dict] = []
        self.seen_by_plant: list[dict] = []
        for name, encoder in [*self._plant_tx.items(), ("ECU_Command", self._ecu_tx)]:
            encoder.encode = self._recording(name, encoder.encode)  # type: ignore[method-assign]

    def _recording(self, name: str, encode: Callable[..., can.Message]) -> Callable[..., Any]:
        def wrapped(*args: Any, **kwargs: Any) -> can.Message:
            frame = encode(*args, **kwargs)
            self.frames[name].append(bytes(frame.data).hex().upper())
            return frame
        return wrapped

    def plant_to_ecu(self, measurements: Any, step: int) -> dict:
        seen = super().plant_to_ecu(measurements, step)
        if step < self.record_steps:
            self.seen_by_ecu.append(seen)
        return seen

    def ecu_to_plant(self, commands: Any, step: int) -> dict:
        seen = super().ecu_to_plant(commands, step)
        if step < self.record_steps:
            self.seen_by_plant.append(seen)
        return seen


# -- helpers -------------------------------------------------------------------------------------
def _run_args(argv: list[str]) -> argparse.Namespace:
    """`hevhil run`'s flags, parsed as `hevhil run` parses them."""
    return build_parser().parse_args(["run", *argv])


def _node_argvs(argv: list[str], folder: Path) -> dict[str, list[str]]:
    """What `hevhil run` passes to each node for the run flags `argv` (one private port, if
    any, for both), with the node's summary file in `folder`."""
    shared = forwarded(argv, private_port(_run_args(argv)))
    return {node: [*shared, "--summary", str(folder / f"{node}.json")]
            for node in ("ecu_node", "plant_node")}


def _forked(name: str, target: Callable[..., int | None], *args: Any,
            stdin_path: Path | None = None) -> Child:
    return Child(name, target=target, args=args, stdin_path=stdin_path)


def _line(test: Callable[[str], bool]) -> Callable[[list[str]], bool]:
    """A predicate on a growing list of lines: some line passes `test` (each line tested once)."""
    cursor = 0

    def seen(lines: list[str]) -> bool:
        nonlocal cursor
        new, cursor = lines[cursor:], len(lines)
        return any(test(line) for line in new)
    return seen


def _frames_after(start: int, match: Callable[[can.Message], bool],
                  count: int = 1) -> Callable[[list[str]], bool]:
    """A predicate on `candump -L` lines: `count` frames after line `start` satisfy `match`."""
    cursor, found = start, 0

    def seen(lines: list[str]) -> bool:
        nonlocal cursor, found
        new, cursor = lines[cursor:], len(lines)
        found += sum(1 for msg in parse_candump_log(new) if match(msg))
        return found >= count
    return seen


def _ip_link(state: str) -> None:
    subprocess.run(["ip", "link", "set", VCAN_CHANNEL, state], check=True, timeout=60,
                   capture_output=True, text=True)


def _standard(msg: can.Message, frame_id: int) -> bool:
    return msg.arbitration_id == frame_id and not msg.is_extended_id


def _injected_frames(dbc: Dbc) -> list[str]:
    """cansend notation: wrong DLC, bad CRC, unknown ID, a well-formed frame on an extended ID."""
    def lowest(name: str) -> dict[str, float]:
        return {s.name: float(s.minimum) for s in dbc.message(name).signals}

    command = bytearray(Encoder(dbc, "ECU_Command").encode(lowest("ECU_Command"), 7).data)
    command[0] ^= 0xFF  # the CRC byte, now wrong
    speeds = Encoder(dbc, "PLANT_Speeds").encode(lowest("PLANT_Speeds"), 7)  # CRC right
    return [
        "0B1#0102030405",  # PLANT_Speeds with 5 bytes instead of 8 (to the ECU)
        f"0A0#{command.hex().upper()}",  # ECU_Command with a wrong CRC (to the plant)
        "123#DEADBEEF",  # an ID in no DBC message
        f"000000B1#{bytes(speeds.data).hex().upper()}",  # PLANT_Speeds' number, 29-bit ID
    ]


def _parse_decode_line(line: str) -> tuple[str, dict[str, str]]:
    """`(ts) vcan0 0A0#... :: ECU_Command(CRC: 1, Step: 48, ...)` -> name, {signal: text}."""
    _, decoded = line.split(" :: ", 1)
    name, body = decoded.rstrip(")").split("(", 1)
    return name, dict(item.split(": ", 1) for item in body.split(", "))


def _same_value(shown: str, value: float, signal: Any) -> bool:
    if signal.choices:
        return shown == str(signal.choices[int(value)])
    return float(shown.split()[0]) == pytest.approx(value, abs=signal.scale / 1000)


# -- one lockstep case III run, shared ------------------------------------------------------------
@dataclass
class LockstepRun:
    n_control: int
    duration_s: float
    exit_codes: dict[str, int]
    outputs: dict[str, str]
    summaries: dict[str, dict]
    result: dict[str, Any]  # what `hevhil run --json` prints for these summaries
    log: list[str]  # candump -L
    frames: list[can.Message]  # the same, parsed
    plain: list[str]  # candump, default format
    dumped: list[str]  # hevhil dump's frame lines
    injected: list[str]
    reference: dict[str, Any]
    wall_s: float


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LockstepRun]:
    folder = tmp_path_factory.mktemp("lockstep")
    dbc = load_dbc(DBC_PATH)
    full = float(load_config(default_config_dir()).scenario.duration_s)
    duration = full if SCENARIO_S == "full" else float(SCENARIO_S)
    n_control = LoopTiming.from_dbc(dbc).control_steps(duration)
    inject_after = min(INJECT_AFTER_STEPS, (3 * n_control) // 4)
    argv = ["--interface", "socketcan", "--channel", VCAN_CHANNEL, "--clock", "lockstep",
            "--case", "III", "--duration", f"{duration:g}", "--peer-timeout",
            f"{PEER_TIMEOUT_S:g}"]
    injected = _injected_frames(dbc)
    log = Candump(VCAN_CHANNEL)
    plain = Candump(VCAN_CHANNEL, log_format=False)
    procs: dict[str, Child] = {}
    try:
        log.start()
        plain.start()
        procs["dump"] = _forked("hevhil dump", _hevhil_main,
                                ["dump", "--interface", "socketcan", "--channel", VCAN_CHANNEL])
        procs["dump"].wait_until(  # said once its socket is bound: it is listening
            _line(lambda line: line.startswith("hevhil dump: socketcan vcan0")), WAIT_S,
            "hevhil dump listening")
        procs["reference"] = _forked("reference", _reference, folder / "reference.json",
                                     duration, min(DECODE_STEPS, inject_after - 100))
        t0 = time.monotonic()
        for node, node_argv in _node_argvs(argv, folder).items():  # the ECU first, as ever
            main = _ecu_main if node == "ecu_node" else _plant_main
            procs[node] = _forked(node, main, node_argv)

        speeds_id = dbc.message("PLANT_Speeds").frame_id
        steps = _frames_after(0, lambda m: _standard(m, speeds_id), count=inject_after)
        log.wait_until(lambda lines: steps(lines) or procs["plant_node"].closed, WAIT_S,
                       f"{inject_after} PLANT_Speeds frames")
        for frame in injected:
            cansend(frame)

        exit_codes = {node: procs[node].wait(WAIT_S) for node in ("ecu_node", "plant_node")}
        wall_s = time.monotonic() - t0
        cansend(MARKER)
        log.wait_until(_frames_after(0, lambda m: format_frame(m) == MARKER), WAIT_S,
                       "end marker in candump -L")
        for lines in (plain, procs["dump"]):
            lines.wait_until(_line(lambda line: line.endswith(PLAIN_MARKER)), WAIT_S,
                             "end marker")
        procs["reference"].wait(WAIT_S)
        summaries = {node: json.loads((folder / f"{node}.json").read_text())
                     for node in ("ecu_node", "plant_node")}
        reference = json.loads((folder / "reference.json").read_text())
        yield LockstepRun(
            n_control=n_control, duration_s=duration, exit_codes=exit_codes,
            outputs={name: proc.tail() for name, proc in procs.items()},
            summaries=summaries, result=combine("III", summaries),
            log=log.stop(), frames=parse_candump_log(log.lines), plain=plain.stop(),
            dumped=[line for line in procs["dump"].lines if line.startswith("  ")],
            injected=injected, reference=reference, wall_s=wall_s)
    finally:
        for proc in procs.values():
            proc.stop()
        log.stop()
        plain.stop()


def _normalised(value: Any) -> Any:
    """As JSON carries it (NaN -> null), so node summaries and in-process results compare."""
    return json.loads(json.dumps(jsonable(value)))


def test_lockstep_case_iii_on_vcan0_equals_in_process(lockstep_run: LockstepRun,
                                                       request: pytest.FixtureRequest) -> None:
    run = lockstep_run
    reporter = request.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:  # the run's pace in the log (record_property breaks xunit2)
        reporter.write_line(f"\nlockstep case III on vcan0: {run.duration_s:g} s scenario, "
                            f"{run.n_control} steps in {run.wall_s:.1f} s wall, "
                            f"{run.n_control / run.wall_s:.0f} steps/s")
    assert run.exit_codes == {"ecu_node": 0, "plant_node": 0}, run.outputs
    plant, ecu = run.summaries["plant_node"], run.summaries["ecu_node"]
    assert plant["error"] is None and ecu["error"] is None
    steps_per_control = LoopTiming.from_dbc(load_dbc(DBC_PATH)).steps_per_control
    assert plant["plant_steps"] == steps_per_control * run.n_control
    assert ecu["control_steps"] == run.n_control
    assert plant["bus"]["sent"]["PLANT_Speeds"] == run.n_control
    assert ecu["bus"]["sent"]["ECU_Command"] == run.n_control
    assert plant["bus"]["send_errors"] == {} and ecu["bus"]["send_errors"] == {}
    expected = _normalised(run.reference["summary"])  # = `hevhil simulate --case III --json`
    got = _normalised({key: run.result.get(key) for key in expected})
    assert got == expected
    assert run.result["clock"] == "lockstep"


def test_control_frames_on_vcan0_are_the_in_process_frames(lockstep_run: LockstepRun) -> None:
    """Every PLANT_Torques, PLANT_Speeds and ECU_Command byte on the bus, in order, is the one
    the in-process run encodes: the values on the wire are the plant's quantised ones."""
    dbc = load_dbc(DBC_PATH)
    injected = set(lockstep_run.injected)
    frames = [m for m in lockstep_run.frames if format_frame(m) not in injected]
    for name in CONTROL_FRAMES:
        frame_id = dbc.message(name).frame_id
        on_bus = [bytes(m.data).hex().upper() for m in frames if _standard(m, frame_id)]
        assert len(on_bus) == lockstep_run.n_control, name
        expected = lockstep_run.reference["frames"][name]
        differ = [i for i, (a, b) in enumerate(zip(on_bus, expected, strict=True)) if a != b]
        assert not differ, f"{name}: {len(differ)} frames differ, the first at step {differ[0]}"


def test_candump_log_decodes_with_cantools_into_the_sent_signals(
        lockstep_run: LockstepRun, tmp_path: Path) -> None:
    dbc = load_dbc(DBC_PATH)
    speeds, command = dbc.message("PLANT_Speeds"), dbc.message("ECU_Command")
    # The log up to the PLANT_Speeds of step DECODE_STEPS: start-up, then whole steps.
    frames = lockstep_run.frames
    ends = [i for i, m in enumerate(frames) if _standard(m, speeds.frame_id)]
    steps = len(lockstep_run.reference["seen_by_ecu"])  # DECODE_STEPS, or fewer in a short run
    prefix = lockstep_run.log[:ends[steps]]
    assert not set(lockstep_run.injected) & {format_frame(m) for m in frames[:len(prefix)]}
    log_path = tmp_path / "candump.log"
    log_path.write_text("\n".join(prefix) + "\n")

    decoder = _forked("cantools decode", _cantools_main,
                      ["decode", "--single-line", str(DBC_PATH)], stdin_path=log_path)
    assert decoder.wait(WAIT_S) == 0, decoder.tail()
    decoded = [line for line in decoder.lines if " :: " in line]
    assert len(decoded) == len(prefix), decoder.tail()

    by_name: dict[str, list[dict[str, str]]] = {}
    for line in decoded:
        name, fields = _parse_decode_line(line)
        by_name.setdefault(name, []).append(fields)
    assert len(by_name["PLANT_Speeds"]) == steps
    assert len(by_name["ECU_Command"]) == steps
    for message, views, seen in (
            (speeds, by_name["PLANT_Speeds"], lockstep_run.reference["seen_by_ecu"]),
            (command, by_name["ECU_Command"], lockstep_run.reference["seen_by_plant"])):
        for step, fields in enumerate(views):
            assert int(fields[STEP]) == step % dbc.step_modulo
            for sig in message.signals:
                if sig.name in (CRC, COUNTER, STEP):
                    continue
                assert _same_value(fields[sig.name], seen[step][sig.name], sig), \
                    f"{message.name} step {step} {sig.name}: {fields[sig.name]} " \
                    f"!= {seen[step][sig.name]}"
    # The motor speed moved during these steps, so the comparison above was not of constants.
    assert len({fields["MotorSpeed"] for fields in by_name["PLANT_Speeds"]}) > 10


def test_injected_bad_frames_are_counted_and_ignored(lockstep_run: LockstepRun) -> None:
    run = lockstep_run
    on_bus = [format_frame(m) for m in run.frames]
    assert all(frame in on_bus for frame in run.injected), "cansend frames not on vcan0"
    assert run.exit_codes == {"ecu_node": 0, "plant_node": 0}, run.outputs
    plant, ecu = run.summaries["plant_node"]["bus"], run.summaries["ecu_node"]["bus"]
    # The wrong DLC reached the ECU (PLANT_Speeds), the wrong CRC the plant (ECU_Command).
    rejected = {
        node: {(name, kind): n for name, state in bus["messages"].items()
               for kind, n in state.items() if kind in ("dlc", "crc", "range", "value_table")}
        for node, bus in (("plant", plant), ("ecu", ecu))}
    assert rejected == {"plant": {("ECU_Command", "crc"): 1},
                        "ecu": {("PLANT_Speeds", "dlc"): 1}}
    # The unknown and the extended ID never reach the decoders: each node's socket has kernel
    # filters for exactly the standard IDs it receives (hevhil.canio.bus.receive_filters), so there
    # is nothing for the decoder's unknown_id / extended_id counters to count on socketcan.
    assert plant["ignored"] == {} and ecu["ignored"] == {}
    # None of it disturbed the run: no counter jump, no timeout, every step answered in time
    # (the metrics equal the in-process run's: test_lockstep_case_iii_on_vcan0_equals_in_process).
    for bus in (plant, ecu):
        for name, state in bus["messages"].items():
            assert state["valid"] and not {"wrong_sequence", "timeout", "lost"} & set(state), \
                (name, state)


def test_hevhil_dump_prints_what_candump_prints(lockstep_run: LockstepRun) -> None:
    run = lockstep_run
    assert run.plain[-1].endswith(PLAIN_MARKER)
    # Same frames, same text: IDs, DLCs and data, and the extra indent of standard IDs once
    # the extended frame came by, as candump does it.
    assert len(run.dumped) == len(run.plain) >= 3 * run.n_control
    assert run.dumped == run.plain
    assert any(line.startswith("  vcan0  000000B1   [8]") for line in run.dumped)


# -- the default bus, and vcan0 down mid-run -----------------------------------------------------
def test_hevhil_run_without_bus_flags_resolves_socketcan_vcan0(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("CAN_INTERFACE", raising=False)
    monkeypatch.delenv("CAN_CHANNEL", raising=False)
    args = _run_args(["--clock", "lockstep"])
    config = hbus.resolve(args)
    assert config == {"interface": "socketcan", "channel": "vcan0"}
    assert hbus.describe(config) == "socketcan vcan0"
    assert private_port(args) is None  # no private multicast port: it is not multicast
    argv = forwarded(["--clock", "lockstep"], private_port(args))
    assert not {"--interface", "--channel", "--bus-kwargs"} & set(argv)  # the nodes resolve it


def test_vcan0_down_mid_run_nodes_go_safe_and_resume(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """Realtime run started as `hevhil run` starts it with no bus flags; vcan0 goes down for
    a simulated second (the command timeout is 6 ms, the torque ramp to zero 0.43 s), then up."""
    monkeypatch.delenv("CAN_INTERFACE", raising=False)
    monkeypatch.delenv("CAN_CHANNEL", raising=False)
    dbc = load_dbc(DBC_PATH)
    db = dbc.db
    ids = {name: dbc.message(name).frame_id for name in ("ECU_Command", "ECU_Status",
                                                         "PLANT_Status")}
    timing = LoopTiming.from_dbc(dbc)
    n_control = timing.control_steps(REALTIME_S)
    argv = ["--clock", "realtime", "--case", "III", "--duration", f"{REALTIME_S:g}",
            "--peer-timeout", f"{PEER_TIMEOUT_S:g}"]

    def status(name: str, flag: str, value: int) -> Callable[[can.Message], bool]:
        def match(msg: can.Message) -> bool:
            return _standard(msg, ids[name]) and \
                db.decode_message(ids[name], bytes(msg.data), decode_choices=False)[flag] == value
        return match

    def progress(lines: list[str]) -> int:
        return sum(1 for line in lines if line.startswith("plant: t="))

    capture = Candump(VCAN_CHANNEL, options=["-D"])  # -D: candump outlives the link going down
    procs: dict[str, Child] = {}
    try:
        capture.start()
        # Each node in a process of its own, not a fork of this one: a fork taken beside the
        # capture's and the other node's reader threads hung one run in two in the guest.
        for node, node_argv in _node_argvs(argv, tmp_path).items():
            procs[node] = Child(node, module_argv(node, *node_argv))
        plant = procs["plant_node"]
        capture.wait_until(_frames_after(0, lambda m: _standard(m, ids["ECU_Command"])), WAIT_S,
                           "ECU_Command before the link goes down")
        plant.wait_until(lambda lines: progress(lines) >= 1, WAIT_S, "plant at t=1 s")
        _ip_link("down")
        down_at = progress(plant.lines)
        plant.wait_until(lambda lines: progress(lines) >= down_at + 1, WAIT_S,
                         "plant running on, link down")
        _ip_link("up")
        up_at = len(capture.lines)
        capture.wait_until(_frames_after(up_at, status("ECU_Status", "PlantDataInvalid", 0)),
                           WAIT_S, "ECU_Status with valid plant data after the link came up")
        capture.wait_until(_frames_after(up_at, status("PLANT_Status", "CommandTimeout", 0)),
                           WAIT_S, "PLANT_Status without CommandTimeout after the link came up")
        exit_codes = {node: proc.wait(WAIT_S) for node, proc in procs.items()}
    finally:
        _ip_link("up")
        for proc in procs.values():
            proc.stop()
        capture.stop()
    outputs = {node: proc.tail(40) for node, proc in procs.items()}
    # Under TCG the loops miss deadlines: a node may end the run in a safe state it entered by
    # a missed deadline in its last cycles (status 3); the outage's own entries are checked below.
    assert set(exit_codes.values()) <= {EXIT_OK, EXIT_SAFE_STATE}, outputs
    for node, prefix in SETTINGS.items():  # resolved by the nodes themselves: socketcan vcan0
        assert f"{prefix}: bus socketcan vcan0" in procs[node].lines, outputs[node]

    plant_s = json.loads((tmp_path / "plant_node.json").read_text())
    ecu_s = json.loads((tmp_path / "ecu_node.json").read_text())
    assert plant_s["error"] is None and ecu_s["error"] is None
    assert plant_s["plant_steps"] == timing.steps_per_control * n_control
    # The bus error, reported: every send while down raised CanOperationError (ENETDOWN) and
    # was counted. (The socket's own ENETDOWN goes to the first send after the link went down,
    # which consumes it, so a node that keeps sending sees no receive error.)
    for summary in (plant_s, ecu_s):
        assert summary["bus"]["send_errors"].get("CanOperationError", 0) >= 1, summary["bus"]
    for node, prefix in SETTINGS.items():  # and said so, once per outage
        lines = procs[node].lines
        assert any(line.startswith(f"{prefix}: ") and " cannot be sent: " in line
                   for line in lines), outputs[node]
        assert any(line.startswith(f"{prefix}: ") and " sent again after " in line
                   for line in lines), outputs[node]
    # The safe state, entered and left: the plant's command guard (hold, then SAFE: torque
    # ramped to zero, clutch open) and the ECU's data guard (safe output, then its mode
    # re-synchronised with the plant's); the frames after `up` above show both resumed.
    # (Under TCG the realtime loop also misses deadlines, so these are "at least once".)
    assert plant_s["safety"]["safe_entries"] >= 1 and plant_s["safety"]["resumed"] >= 1
    assert plant_s["bus"]["messages"]["ECU_Command"].get("timeout", 0) >= 1
    assert ecu_s["safety"]["safe_entries"] >= 1 and ecu_s["safety"]["resyncs"], ecu_s["safety"]
    assert ecu_s["bus"]["messages"]["PLANT_Speeds"].get("timeout", 0) >= 1
