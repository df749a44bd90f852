"""A node's process made ready for its real-time loop, before the loop's clock starts.

`prepare()` runs once, after the bus is open and before the first deadline (and, for the ECU,
before its first heartbeat: the plant starts its clock when it hears one, so both nodes are
ready before step 0):

- the first calls: every message the node sends and receives encoded and decoded on scratch
  codecs (`codec_first_calls`), and the node's own step on a copy of its state, so what Python
  does only once (imports inside functions, caches, the interpreter's specialisation of hot
  code) happens now and not in the first periods;
- a full collection and `gc.freeze()`: the start-up heap (the imports' objects) moves to a
  permanent generation that later collections do not walk. A full collection of it takes
  12-45 ms on a 2-core VM, tens of 1 ms periods;
- `mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)` where permitted without a limit
  (`lock_memory`): pages once touched stay in RAM, so no deadline waits on the swap. ONFAULT
  locks pages as they are touched rather than faulting in every mapping at once (each
  thread's 8 MiB stack would become resident).

`HEVHIL_WARM_UP=0` skips it all, to measure what it buys (`python -m benchmarks.first_second`).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import resource
from collections.abc import Callable
from pathlib import Path

from hevhil.protocol.codec import Decoder, Encoder
from hevhil.protocol.dbc import Dbc

MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4  # linux/mman.h
CAP_IPC_LOCK = 14  # linux/capability.h
SWITCH = "HEVHIL_WARM_UP"


def enabled() -> bool:
    return os.environ.get(SWITCH, "1") != "0"


def prepare(first_calls: Callable[[], None]) -> str:
    """Warm the process up for its loop; one line saying what it did and what it was granted."""
    if not enabled():
        return f"warm-up skipped ({SWITCH}=0)"
    first_calls()
    gc.collect()
    gc.freeze()
    return f"warm-up done, {gc.get_freeze_count()} start-up objects frozen; {lock_memory()}"


def codec_first_calls(dbc: Dbc, node: str) -> dict[str, float]:
    """Encode and decode, on scratch codecs, every message `node` sends or receives; the
    received messages' decoded values, for a first step of the node's model on a copy.

    The values are zeros (the encoder clamps them into each signal's range); nothing is sent
    and no counter or state of the node's own codecs moves."""
    own, anyone = Decoder(dbc, node), Decoder(dbc)
    received: dict[str, float] = {}
    for message in (*dbc.sent_by(node), *dbc.received_by(node)):
        encoder = Encoder(dbc, message.name)
        frame = encoder.encode(dict.fromkeys(encoder.signal_names, 0.0), step=0)
        anyone.decode(frame, 0)
        received.update(own.decode(frame, 0) or {})
    return received


def lock_memory() -> str:
    """mlockall where permitted; what it got, in a few words.

    Only without a memory-lock limit (CAP_IPC_LOCK, or RLIMIT_MEMLOCK unlimited): under a
    finite limit, MCL_FUTURE would make every later allocation past it fail, a MemoryError
    in the middle of a run, so a limited process is left unlocked and says why."""
    limit = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
    if limit != resource.RLIM_INFINITY and not has_ipc_lock():
        return f"memory not locked (RLIMIT_MEMLOCK {limit // 1024} KiB, no CAP_IPC_LOCK)"
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) != 0:
            return f"memory not locked ({os.strerror(ctypes.get_errno())})"
    except (OSError, AttributeError) as exc:
        return f"memory not locked ({type(exc).__name__})"
    return "memory locked (mlockall, on fault)"


def has_ipc_lock(status: Path = Path("/proc/self/status")) -> bool:
    """Whether this process holds CAP_IPC_LOCK (bit 14 of CapEff): no memory-lock limit."""
    try:
        for line in status.read_text().splitlines():
            if line.startswith("CapEff:"):
                return bool(int(line.split()[1], 16) >> CAP_IPC_LOCK & 1)
    except (OSError, ValueError, IndexError):
        pass
    return False
