"""The dashboard's one door to the project's frame judging: every frame is checked as the node
that receives it checks it, by the nodes' own code.

That code is `hevhil.protocol.codec.Decoder`, the one frame pipeline (kind, DLC, E2E profile-2 CRC,
range, value table, then the alive counter through `hevhil.protocol.receiver.MessageState`), here
without a node: it takes every DBC message. The rest of the dashboard sees `judge()`,
`state()` and `ignored`.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import can

from hevhil.protocol.codec import Decoder
from hevhil.protocol.dbc import Dbc
from hevhil.protocol.receiver import MessageState


@dataclass(frozen=True)
class Verdict:
    """One frame judged: its DBC message (None: not one of the DBC's) and its physical values
    (None: rejected, counted in the message's state)."""

    message: str | None
    values: dict[str, float] | None


class FrameJudge:
    """Judges every frame of the DBC, whichever node sent it (the nodes' own frame pipeline,
    `Decoder` without a node)."""

    def __init__(self, dbc: Dbc, start_ns: int) -> None:
        self._decoder = Decoder(dbc, start_ns=start_ns)
        self._names = {dbc.message(name).frame_id: name for name in self._decoder.states}

    @property
    def messages(self) -> list[str]:
        """The judged messages, by frame ID."""
        return [self._names[i] for i in sorted(self._names)]

    def judge(self, msg: can.Message, now_ns: int) -> Verdict:
        """Check one frame at `now_ns` (the frame's own receive time)."""
        values = self._decoder.decode(msg, now_ns)
        known = not (msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame)
        return Verdict(self._names.get(msg.arbitration_id) if known else None, values)

    @property
    def decoder(self) -> Decoder:
        """The pipeline itself (the bus events follow its states)."""
        return self._decoder

    def state(self, message: str) -> MessageState:
        """The receiver state (counters, last good time, validity) of one message."""
        return self._decoder.states[message]

    @property
    def ignored(self) -> Counter[str]:
        """Frames that are no DBC message at all, by kind (unknown_id, extended_id, ...)."""
        return Counter(self._decoder.ignored)
