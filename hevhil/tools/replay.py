"""`hevhil replay LOG --into ecu|plant`: a recorded run played back into one node, open loop,
and that node's answers compared with the recording's, signal by signal.

It starts the node itself (`python -m ecu_node` or `python -m plant_node` through
`hevhil.harness.supervisor`, on the lockstep clock, for the recording's number of steps), or
with --external uses one already running on the bus, and plays it the other node's recorded
frames (`hevhil.harness.playback`: step by step, waiting for its answers, so nothing depends on
timing). It takes the nodes' own flags (`node_flags()`) and passes them on as typed: --config
points the node at a changed controller or plant, --dbc at another DBC, --duration replays the
first S seconds only. Unless given, --case and --config are the recording's (its FILE.json
sidecar; the case else from its ECU_Status frames). A udp_multicast replay with no bus flags
gets a free port of its own, as `hevhil run` does.

The comparison (`hevhil.analysis.compare`) is printed as a table, or as one JSON object with
--json; --figure PNG draws the signals that differ (matplotlib, the plot extra); --log FILE
records the replay's frames. Exit status 0 when every judged signal is within the tolerance,
1 when one is not (or the node failed), 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from hevhil.analysis.compare import Comparison, answers, check_timing_signals, compare, render
from hevhil.canio import bus as hbus
from hevhil.canio.recording import (
    add_log_argument,
    check_format,
    check_log_path,
    open_log,
    read_log,
    sidecar_path,
)
from hevhil.config.paths import shown
from hevhil.console import plural
from hevhil.errors import ConfigError, LogError
from hevhil.harness.playback import Playback, frames_of, leader, step_message
from hevhil.harness.runner import private_port
from hevhil.harness.supervisor import Child, module_argv
from hevhil.protocol.dbc import CASE_SIGNAL, Dbc, load_dbc
from hevhil.runtime.node_cli import (
    DEFAULT_CASE,
    EXIT_FAILED,
    EXIT_OK,
    PeerLost,
    node_flags,
)

NODES = {"ecu": ("ECU", "ecu_node"), "plant": ("PLANT", "plant_node")}
RECORDED = "the recording's"  # --case's default here: what the recording ran
SPEEDS = ("1", "max")
QUIET_S = 0.2  # after the last step: the node's last cyclic frames
EXIT_WAIT_S = 30.0  # for the node's process to end once it answered its last step

log = logging.getLogger(__name__)


def parser_options() -> dict[str, Any]:
    # allow_abbrev off: the node's flags are passed on as typed, so they must be whole
    return {"parents": [node_flags()], "allow_abbrev": False}


def _add_own(parser: argparse.ArgumentParser | argparse._ArgumentGroup,
             required: bool = True) -> None:
    parser.add_argument("--into", choices=tuple(NODES), required=required,
                        help="the node to play the recording into (the other node's frames "
                             "are played)")
    parser.add_argument("--speed", choices=SPEEDS, default="max",
                        help="1: at the recorded pace (python-can's MessageSync); max: as fast "
                             "as the node answers (default: %(default)s)")
    parser.add_argument("--external", action="store_true",
                        help="use a node already running on the bus instead of starting one")
    parser.add_argument("--tolerance", type=float, default=1.0, metavar="STEPS",
                        help="how far a signal may part from the recording, in DBC steps of "
                             "that signal (its scale) (default: %(default)s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--figure", type=Path, metavar="PNG",
                        help="draw the signals that differ, recorded against replayed")
    add_log_argument(parser)


def add_replay_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, metavar="LOG",
                        help="the recorded run (.log, .asc, .blf or .mf4)")
    parser.set_defaults(case=RECORDED, clock="lockstep")  # lockstep only (see run_replay)
    _add_own(parser.add_argument_group("hevhil replay"))


def node_tokens(tokens: list[str], recording: Path) -> list[str]:
    """The tokens of `hevhil replay` the node gets: all but LOG and replay's own flags."""
    rest = list(tokens)
    for i, token in enumerate(rest):
        if not token.startswith("-") and Path(token) == recording:
            del rest[i]
            break
    own = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    _add_own(own, required=False)
    return own.parse_known_args(rest)[1]


@dataclass(frozen=True)
class Resolved:
    """What the replay runs with, and where each came from."""

    case: str
    case_from: str
    config: Path | None
    config_from: str


def resolve(args: argparse.Namespace, frames: list[can.Message], dbc: Dbc,
            source: Path) -> Resolved:
    """--case and --config: as given, else the recording's."""
    sidecar = _sidecar(source)
    if args.case != RECORDED:
        case, case_from = args.case, "--case"
    elif sidecar.get("case"):
        case, case_from = str(sidecar["case"]), f"from {sidecar_path(source).name}"
    else:
        recorded = _recorded_case(frames, dbc)
        case, case_from = (recorded, "from its ECU_Status") if recorded else \
            (DEFAULT_CASE, "the default")
    dbc.case_code(case)
    folder = sidecar.get("config_folder")
    if args.config is not None:
        return Resolved(case, case_from, args.config, "--config")
    if folder and Path(folder).is_dir():
        return Resolved(case, case_from, Path(folder), f"from {sidecar_path(source).name}")
    return Resolved(case, case_from, None, "the node's default")


def _sidecar(source: Path) -> dict[str, Any]:
    try:
        info = json.loads(sidecar_path(source).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return info if isinstance(info, dict) else {}


def _recorded_case(frames: list[can.Message], dbc: Dbc) -> str | None:
    status = next((m for m in dbc.db.messages if CASE_SIGNAL in dbc.app_signals(m.name)), None)
    if status is None:
        return None
    labels = {dbc.case_code(case): case for case in dbc.cases}
    bits = dbc.layout(status.name).signal(CASE_SIGNAL)
    for msg in frames:
        if msg.arbitration_id == status.frame_id:
            return labels.get(bits.raw(bytes(msg.data)))
    return None


def window(played: list[can.Message], recorded: dict[str, list[bytes]], dbc: Dbc, node: str,
           steps: int) -> tuple[list[can.Message], dict[str, list[bytes]]]:
    """The first `steps` steps of the recording: the frames to play, the answers to compare."""
    other = next(n for n in dbc.nodes if n != node)
    step_id = dbc.message(step_message(dbc, other)).frame_id
    seen, cut = 0, len(played)
    for i, msg in enumerate(played):
        if msg.arbitration_id == step_id:
            if seen == steps:
                cut = i
                break
            seen += 1
    kept = {name: frames[:math.ceil(steps / dbc.control_steps(name))]
            for name, frames in recorded.items()}
    return played[:cut], kept


def run_replay(args: argparse.Namespace) -> int:
    source = check_format(args.recording)
    if args.log is not None:
        check_log_path(args.log)
    if args.clock != "lockstep":
        raise ConfigError("--clock: a replay runs the node on the lockstep clock (its step "
                          "counter is the replay's)")
    if args.figure is not None:
        _require_matplotlib()
    node, module = NODES[args.into]
    dbc = load_dbc(args.dbc)
    check_timing_signals(dbc)
    frames = list(read_log(source))
    other = next(n for n in dbc.nodes if n != node)
    played = frames_of(frames, dbc, other)
    if not played:
        raise LogError(f"{source}: no frames of the {other} to play into the {node}")
    recorded = answers(frames, dbc, node)
    if not any(recorded.values()):
        raise LogError(f"{source}: no frames of the {node} to compare its answers with")
    leads = leader(frames, dbc, source) == node
    if args.duration is not None:
        played, recorded = window(played, recorded, dbc, node,
                                  round(args.duration * 1e9 / dbc.control_period_ns))
    resolved = resolve(args, frames, dbc, source)
    _check_dbc(source, dbc)
    port = None if args.external else private_port(args)
    bus_args = argparse.Namespace(**vars(args))
    if port is not None:
        bus_args.bus_kwargs = {"port": port}
    bus, description = hbus.open_bus(bus_args, [m.frame_id for m in dbc.sent_by(node)])
    recorder = None if args.log is None else open_log(
        args.log, case=resolved.case, dbc=dbc, bus=description, role="replay",
        extra={"replayed": str(source), "into": args.into})
    child: Child | None = None
    try:
        playback = Playback(bus, dbc, node, played, leads=leads, source=source,
                            timeout_s=args.peer_timeout, pace=args.speed == "1",
                            recorder=recorder, alive=lambda: child is None or child.poll() is None)
        log.info("%s: %d steps of case %s (%s) into the %s; config %s (%s); bus %s; speed %s",
                 source, playback.steps, resolved.case, resolved.case_from, node,
                 shown(resolved.config) if resolved.config else "default",
                 resolved.config_from, description, args.speed)
        if not args.external:
            child = Child(module, module_argv(module, *_node_argv(args, resolved, playback.steps,
                                                                  dbc, port)), on_line=_relay)
        try:
            playback.run()
            playback.drain(QUIET_S)
        except PeerLost as exc:
            log.error("%s", exc)
            return EXIT_FAILED
        status = None if child is None else child.wait(EXIT_WAIT_S)
    finally:
        if child is not None:
            child.stop()
        bus.shutdown()
        if recorder is not None:
            recorder.stop()
    comparison = compare(recorded, answers(playback.answers, dbc, node), dbc, node,
                         args.tolerance)
    _report(args, source, resolved, playback, comparison, status)
    return EXIT_OK if comparison.passed and not status else EXIT_FAILED


def _node_argv(args: argparse.Namespace, resolved: Resolved, steps: int, dbc: Dbc,
               port: int | None) -> list[str]:
    argv = node_tokens(list(getattr(args, "tokens", [])), args.recording)
    argv += ["--clock", "lockstep", "--case", resolved.case,
             "--duration", repr(steps * dbc.control_period_ns / 1e9)]
    if resolved.config is not None and args.config is None:
        argv += ["--config", str(resolved.config)]
    if port is not None:
        argv += ["--bus-kwargs", f"port={port}"]
    return argv


def _check_dbc(source: Path, dbc: Dbc) -> None:
    recorded = (_sidecar(source).get("dbc") or {}).get("hash32")
    if recorded is not None and recorded != f"0x{dbc.hash32:08X}":
        log.warning("%s was recorded with DBC hash %s, this replay uses %s (0x%08X): the node "
                    "will see its peer's DbcHash differ", source, recorded, dbc.path, dbc.hash32)


def _require_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401 - only whether it is there
    except ImportError:
        raise ConfigError("--figure needs matplotlib, the plot extra: "
                          "pip install 'hevhil[plot]'") from None


def _relay(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _report(args: argparse.Namespace, source: Path, resolved: Resolved, playback: Playback,
            comparison: Comparison, status: int | None) -> None:
    if status:
        log.error("the %s exited with status %d", NODES[args.into][1], status)
    rate = playback.steps / playback.wall_s if playback.wall_s > 0 else 0.0
    if args.figure is not None:
        if comparison.differing:
            from hevhil.analysis.plots import replay_figure

            replay_figure(comparison, args.figure, f"{source.name} into the "
                          f"{comparison.node}")
            log.info("figure: %s", args.figure)
        else:
            log.info("no signal differs: no figure drawn")
    if args.json:
        result = {"log": str(source), "into": args.into, "case": resolved.case,
                  "config": None if resolved.config is None else str(resolved.config),
                  "steps": playback.steps, "wall_s": playback.wall_s,
                  "start_s": playback.start_s, "speed": args.speed,
                  "external": args.external, "node_exit_status": status,
                  **comparison.as_dict()}
        print(json.dumps(result, indent=2))
        return
    print(f"hevhil replay: {source.name} into the {comparison.node}, case {resolved.case}: "
          f"{plural(playback.steps, 'step')} in {playback.wall_s:.2f} s ({rate:.0f} steps/s, speed "
          f"{args.speed}; the node answered {playback.start_s:.2f} s after the replay began)")
    print(render(comparison))
