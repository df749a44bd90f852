"""The dashboard's one door to the project's frame judging: every frame is checked as the node
that receives it checks it, by the nodes' own code.

Today that code is `hevhil.codec.Decoder` (kind, DLC, E2E profile-2 CRC, raw range, value
table, then the alive counter through `hevhil.receiver.MessageState`). A Decoder takes one
node's view, so the dashboard holds one per DBC node: the ECU's judges the plant's frames and
the plant's the ECU's. Issue 13 replaces this with one frame pipeline; only this module
changes then: the rest of the dashboard sees `judge()`, `state()` and `ignored`.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import can

from hevhil.codec import Decoder
from hevhil.dbc import Dbc
from hevhil.receiver import MessageState


@dataclass(frozen=True)
class Verdict:
    """One frame judged: its DBC message (None: not one of the DBC's) and its physical values
    (None: rejected, counted in the message's state)."""

    message: str | None
    values: dict[str, float] | None


class FrameJudge:
    """Judges every frame of the DBC, whichever node sent it."""

    def __init__(self, dbc: Dbc, start_ns: int) -> None:
        self._by_id: dict[int, Decoder] = {}
        self._names: dict[int, str] = {}
        self._decoders = [Decoder(dbc, node, start_ns) for node in dbc.nodes]
        for decoder in self._decoders:
            for name, state in decoder.states.items():
                frame_id = dbc.message(name).frame_id
                self._by_id.setdefault(frame_id, decoder)
                self._names.setdefault(frame_id, state.name)
        self._unknown: Counter = Counter()

    @property
    def messages(self) -> list[str]:
        """The judged messages, by frame ID."""
        return [self._names[i] for i in sorted(self._names)]

    def judge(self, msg: can.Message, now_ns: int) -> Verdict:
        """Check one frame at `now_ns` (the frame's own receive time)."""
        decoder = self._by_id.get(msg.arbitration_id)
        if decoder is None:
            self._unknown["unknown_id"] += 1
            return Verdict(None, None)
        values = decoder.decode(msg, now_ns)
        name = self._names[msg.arbitration_id]
        return Verdict(None if msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame
                       else name, values)

    def state(self, message: str) -> MessageState:
        """The receiver state (counters, last good time, validity) of one message."""
        for decoder in self._decoders:
            if message in decoder.states:
                return decoder.states[message]
        raise KeyError(message)

    @property
    def ignored(self) -> Counter:
        """Frames that are no DBC message at all, by kind (unknown_id, extended_id, ...)."""
        total = Counter(self._unknown)
        for decoder in self._decoders:
            total.update({k: v for k, v in decoder.ignored.items() if k != "own_frame"})
        return total
