"""The server core on its own: whatever bytes arrive, an answer the standard allows, or the
silence it asks for; never an exception."""

from __future__ import annotations

import random

from uds_bench import SECRET, Bench, live_values

from ecu_node.diag.live import LiveBoard
from ecu_node.diag.nrc import Nrc
from ecu_node.diag.server import UdsServer
from hevhil.protocol.uds.security import key_for

VALID = [bytes.fromhex(h) for h in (
    "10 03", "10 01", "10 83", "3E 00", "3E 80", "22 F186 FD02 FD20", "22 F195", "27 01",
    "27 02 00000000",
    "2E FD20 000007D0", "2E FD21 0001D4C0", "19 01 2D", "19 02 FF", "19 04 D0B187 FF",
    "19 06 D0B187 01", "14 FFFFFF", "11 01", "11 83", "31 01 02 03")]
ALL_NRCS = {0x11, 0x12, 0x13, 0x22, 0x24, 0x31, 0x33, 0x35, 0x36, 0x37, 0x7F}


def _mutated(rng: random.Random, request: bytes) -> bytes:
    """A valid request, or one cut short, lengthened or with a byte changed."""
    kind = rng.randrange(4)
    if kind == 1:
        return request[:rng.randrange(len(request))]
    if kind == 2:
        return request + rng.randbytes(rng.randint(1, 3))
    if kind == 3:
        i = rng.randrange(len(request))
        return request[:i] + rng.randbytes(1) + request[i + 1:]
    return request


def _allowed(request: bytes, answer: bytes | None, functional: bool) -> bool:
    if answer is None:  # silence: a suppressed positive answer, or functional NRCs
        return True
    sid = request[0] if request else 0
    if answer[0] == 0x7F:
        nrc = Nrc(answer[2])  # ValueError if the code is not one we send
        return len(answer) == 3 and answer[1] == sid and nrc != Nrc.GENERAL_REJECT and not (
            functional and nrc in {Nrc.SERVICE_NOT_SUPPORTED, Nrc.REQUEST_OUT_OF_RANGE,
                                   Nrc.SUBFUNCTION_NOT_SUPPORTED})
    return answer[0] == sid + 0x40


def test_random_requests_get_well_formed_answers(bench: Bench) -> None:
    rng = random.Random(16)
    server, seen = bench.server, set()
    bench.memory.report(0xD0B187, True, bench.context())
    seed = b""
    for i in range(20_000):
        request = _mutated(rng, rng.choice(VALID))
        if rng.random() < 0.05 and seed:  # now and then the right key for the last seed
            request = b"\x27\x02" + key_for(SECRET, seed)
        functional = rng.random() < 0.2
        bench.live.publish(live_values(clutch_slipping=rng.random() < 0.1))
        answer = server.handle(request, 1000.0 + i * 0.05, functional)
        assert _allowed(request, answer, functional), (request.hex(), answer)
        if answer and answer[:2] == b"\x67\x01":
            seed = answer[2:]
        if answer and answer[0] == 0x7F:
            seen.add(answer[2])
    assert server.counts["internal_error"] == 0
    assert server.counts["positive"] > 2000 and seen == ALL_NRCS


def test_an_empty_request_is_an_incorrect_length(bench: Bench) -> None:
    assert bench.server.handle(b"", 0.0) == bytes([0x7F, 0x00, 0x13])


class BrokenBoard(LiveBoard):
    def latest(self):  # a bug behind a live value
        raise RuntimeError("boom")


def test_a_bug_behind_a_service_is_general_reject_not_a_crash(bench: Bench) -> None:
    server = UdsServer(bench.catalog, bench.server.identity, BrokenBoard(), bench.memory,
                       bench.calibration, bench.server.security)
    assert server.handle(bytes.fromhex("22 FD02"), 0.0) == bytes([0x7F, 0x22, 0x10])
    assert server.handle(bytes.fromhex("22 F186"), 0.0)[0] == 0x62  # the rest still answers
    assert server.counts["internal_error"] == 1
