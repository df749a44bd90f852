"""One node's recorded frames played back into the other, step by step (`hevhil replay`).

The node under test runs on the replay's step counter, in lockstep with the recording as it
would be with its real peer. Which node leads a step is read from the recording (`leader`: the
sender of its first step frame, the plant, whose PLANT_Speeds Step the ECU's ECU_Command echoes):

- into the ECU (it follows): the plant's recorded frames in order; after each step frame
  (PLANT_Speeds, step k) wait for the ECU's step frame of step k (ECU_Command) before the next.
  Before the first, wait until the ECU is heard (a lockstep ECU announces itself with its
  heartbeat while it waits).
- into the plant (it leads): the ECU's recorded frames in order; before each step frame
  (ECU_Command, step k) wait for the plant's step frame of step k, which a lockstep plant sends
  and then waits on. Before step 0 the plant waits for the ECU's heartbeat: what the recording
  holds before the ECU's first step frame is sent, and its last frame re-sent every ANNOUNCE_S
  until the plant is heard, as a waiting ECU announces itself (a plant that was still starting
  missed the first; one that hears two takes the second for a repeat, which changes nothing).

The frames are python-can Messages from `read_log`, sent as recorded (CRC, alive counter and
Step included) as copies without the channel and direction of the log. `pace` plays them at the
recorded pace (python-can's `MessageSync`, as `can.player` does), waiting for the node's answers
all the same; otherwise as fast as the node answers. Every wait is bounded by `timeout_s`, and
a node whose process ended (`alive`) is told at once rather than after the timeout.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import can

from hevhil.canio.inbox import BusReader
from hevhil.canio.recording import Recorder
from hevhil.console import plural
from hevhil.errors import BusError, DbcError, LogError
from hevhil.protocol.dbc import CONTROL_MESSAGES, STEP, Dbc
from hevhil.runtime.node_cli import PeerLost

POLL_S = 0.1  # how often a wait looks whether the node's process still runs
ANNOUNCE_S = 0.1  # how often a leader that has not spoken yet is sent the start-up frame again


def step_message(dbc: Dbc, node: str) -> str:
    """The control message `node` sends that carries the Step (PLANT_Speeds, ECU_Command)."""
    names = [m.name for m in dbc.sent_by(node) if m.name in CONTROL_MESSAGES
             and dbc.has_step(m.name)]
    if len(names) != 1:
        raise DbcError(f"{dbc.path}: node {node} sends {len(names)} control messages with a "
                       f'"{STEP}" signal ({", ".join(names) or "none"}): a lockstep replay '
                       "needs exactly one")
    return names[0]


def leader(frames: Iterable[can.Message], dbc: Dbc, source: Path) -> str:
    """The node whose step frame comes first in the recording: it leads each step."""
    senders = {dbc.message(step_message(dbc, node)).frame_id: node for node in dbc.nodes}
    for msg in frames:
        if msg.arbitration_id in senders:
            return senders[msg.arbitration_id]
    names = ", ".join(step_message(dbc, node) for node in dbc.nodes)
    raise LogError(f"{source}: no frame carrying the Step ({names}): not a log of a hevhil run")


def frames_of(frames: Iterable[can.Message], dbc: Dbc, node: str) -> list[can.Message]:
    """`node`'s frames (its DBC sender) as clean copies to send: ID, data, recorded time."""
    ids = {m.frame_id for m in dbc.sent_by(node)}
    return [can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                        is_extended_id=msg.is_extended_id, data=bytes(msg.data))
            for msg in frames if msg.arbitration_id in ids
            and not (msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id)]


class Playback:
    """Plays `played` (the other node's frames) into `node` on `bus`; `answers` holds every
    frame `node` sent, in the order they came."""

    def __init__(self, bus: can.BusABC, dbc: Dbc, node: str, played: list[can.Message], *,
                 leads: bool, source: Path, timeout_s: float, pace: bool = False,
                 recorder: Recorder | None = None,
                 alive: Callable[[], bool] = lambda: True) -> None:
        self.bus, self.node, self.leads = bus, node, leads
        self.timeout_s, self.pace, self.recorder, self.alive = timeout_s, pace, recorder, alive
        self.reader = BusReader(bus, [] if recorder is None else [recorder])
        self.answers: list[can.Message] = []
        other = next(n for n in dbc.nodes if n != node)
        self._other_step = dbc.message(step_message(dbc, other)).frame_id
        self._node_step = dbc.message(step_message(dbc, node)).frame_id
        self._step_bits = dbc.layout(step_message(dbc, other)).signal(STEP)
        self._modulo = dbc.step_modulo
        self.steps = _check_steps(played, self._other_step, self._step_bits.raw, self._modulo,
                                  source, step_message(dbc, other))
        # into the leader, what comes before the other's first step frame starts it (_start);
        # into a follower, every frame is played in order
        first = next(i for i, msg in enumerate(played) if msg.arbitration_id == self._other_step)
        self._before, self._rest = (played[:first], played[first:]) if leads else ([], played)
        if leads and not self._before:
            raise LogError(f"{source}: no {other} frame before its first step frame: nothing "
                           f"to start the {node} with (a lockstep {node.lower()} waits for the "
                           f"{other}'s heartbeat)")
        self._heard_steps = 0
        self.start_s = 0.0  # waiting for the node to be heard
        self.wall_s = 0.0  # from its first step to its last

    def run(self) -> None:
        """Play every frame; return once the node answered the last step."""
        started = time.monotonic()
        self._start()
        self.start_s, started = time.monotonic() - started, time.monotonic()
        step = 0
        for msg in self._paced(self._rest):
            is_step = msg.arbitration_id == self._other_step
            if is_step and self.leads:
                self._await_node_step(step)
            self._send(msg)
            if is_step and not self.leads:
                self._await_node_step(step)
            step += is_step
        self.wall_s = time.monotonic() - started

    def drain(self, quiet_s: float) -> None:
        """Take what the node still sends until it has been quiet for `quiet_s`."""
        while self._receive(quiet_s):
            pass

    # -- start-up -----------------------------------------------------------------------
    def _start(self) -> None:
        """Into a follower: wait until it is heard. Into the leader: announce (see above)."""
        deadline = time.monotonic() + self.timeout_s
        for msg in self._before if self.leads else ():
            self._send(msg)
        resend_at = time.monotonic() + (ANNOUNCE_S if self.leads else self.timeout_s)
        while not self.answers:
            now = time.monotonic()
            if now >= deadline:
                raise PeerLost(f"no frame of the {self.node} within {self.timeout_s:g} s: is "
                               f"it running on the same bus, on the lockstep clock? (a node "
                               f"still starting on a busy host: give it --peer-timeout S)")
            if self.leads and now >= resend_at:
                self._send(self._before[-1])
                resend_at = now + ANNOUNCE_S
            self._receive(min(POLL_S, resend_at - now, deadline - now))
            self._check_alive()

    # -- frames -------------------------------------------------------------------------
    def _paced(self, frames: list[can.Message]) -> Iterator[can.Message]:
        return iter(can.MessageSync(frames)) if self.pace else iter(frames)

    def _send(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg)
        except can.CanError as exc:
            raise BusError(f"cannot send frame 0x{msg.arbitration_id:X}: {exc}") from exc
        if self.recorder is not None:
            self.recorder.log(can.Message(arbitration_id=msg.arbitration_id,
                                          is_extended_id=msg.is_extended_id, data=msg.data))

    def _receive(self, timeout_s: float) -> bool:
        """One frame of the node (waiting up to `timeout_s`); False if none came."""
        item = self.reader.get(max(timeout_s, 0.0))
        if item is None:
            return False
        msg = item[1]
        self.answers.append(msg)
        if msg.arbitration_id == self._node_step:
            self._heard_steps += 1
        return True

    def _await_node_step(self, step: int) -> None:
        """Until the node's step frame of `step` came (bounded)."""
        deadline = time.monotonic() + self.timeout_s
        while self._heard_steps <= step:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise PeerLost(f"no step frame of the {self.node} for step {step} within "
                               f"{self.timeout_s:g} s (after {plural(self._heard_steps, 'step')})")
            if not self._receive(min(POLL_S, remaining)):
                self._check_alive()

    def _check_alive(self) -> None:
        if not self.alive():
            raise PeerLost(f"the {self.node} stopped after {plural(self._heard_steps, 'step')}")


def _check_steps(played: list[can.Message], step_id: int, step_of: Callable[[bytes], int],
                 modulo: int, source: Path, name: str) -> int:
    """How many steps `played` holds; LogError where one is missing or out of order."""
    steps = 0
    for msg in played:
        if msg.arbitration_id != step_id:
            continue
        found = step_of(bytes(msg.data))
        if found != steps % modulo and not steps:
            raise LogError(f"{source}: the first {name} has Step {found}, not 0: the log does "
                           "not begin with the run, and a replay needs every step from the "
                           "first")
        if found != steps % modulo:
            raise LogError(f"{source}: {name} of step {steps} missing (the next one has Step "
                           f"{found}): a replay needs every step from the run's first")
        steps += 1
    if not steps:
        raise LogError(f"{source}: no {name} frame to play")
    return steps
