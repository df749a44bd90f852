"""The UDS server core (ISO 14229-1): `handle(request, now) -> response`, no I/O, no clock.

Written by hand: udsoncan, the ecosystem's UDS library, is a client. The services:

====  ===========================  ==========================================================
0x10  DiagnosticSessionControl     default (1), extended (3); answers P2 / P2*; relocks
0x3E  TesterPresent                keeps a non-default session; S3 = 5 s without a request
                                   falls back to default (checked on the next request's time)
0x22  ReadDataByIdentifier         several DIDs; unknown ones are left out, none known: 0x31
0x2E  WriteDataByIdentifier        calibration DIDs, extended session, after 0x27
0x27  SecurityAccess               level 1, extended session (ecu_node.diag.security)
0x19  ReadDTCInformation           0x01 count, 0x02 list by status mask, 0x04 snapshot
                                   records, 0x06 extended data (occurrence counter)
0x14  ClearDiagnosticInformation   every DTC (0xFFFFFF) or one
0x11  ECUReset                     hard (1), soft (3): `take_reset()` tells the node
====  ===========================  ==========================================================

Checks run in the standard's order (ISO 14229-1 7.5): service supported (0x11), supported in
the session (0x7F), then per service the length (0x13), the sub-function (0x12), security
(0x33), conditions (0x22) and ranges (0x31). The suppressPosRspMsgIndicationBit of a
sub-function silences a positive answer, never a negative one; to a functional request the
server stays silent rather than answer 0x11, 0x12, 0x31, 0x7E or 0x7F. Anything else that goes
wrong inside is NRC 0x10 generalReject: a request never crashes the server or goes unanswered.
"""

from __future__ import annotations

import importlib.metadata
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from ecu_node.diag.calibration import Calibration
from ecu_node.diag.fault_memory import FaultMemory, Snapshot
from ecu_node.diag.live import READERS, LiveBoard
from ecu_node.diag.nrc import SUPPRESSED_WHEN_FUNCTIONAL, Nrc, Refused
from ecu_node.diag.security import SecurityAccess
from hevhil.protocol.dbc import Dbc
from hevhil.protocol.uds import dtcs
from hevhil.protocol.uds.catalog import (
    P2_SERVER_S,
    P2_STAR_SERVER_S,
    S3_SERVER_S,
    Catalog,
    Did,
    Session,
)
from hevhil.protocol.uds.security import KEY_LENGTH, LEVEL

NEGATIVE = 0x7F
POSITIVE_OFFSET = 0x40
SUPPRESS_POSITIVE = 0x80
MAX_RESPONSE = 4095  # ISO-TP's largest classical-CAN payload
HARD_RESET, SOFT_RESET = 0x01, 0x03
DTC_FORMAT_ISO14229 = 0x01
BOTH = frozenset(Session)
EXTENDED_ONLY = frozenset({Session.EXTENDED})
SNAPSHOT_VALUES: dict[str, Callable[[Snapshot], float | int]] = {
    "ecu_time": lambda s: s.time_s, "mode": lambda s: s.mode,
    "vehicle_speed": lambda s: s.vehicle_speed_kmh, "message_id": lambda s: s.message_id}


@dataclass(frozen=True)
class Identity:
    """What the ECU says about itself (F18C, F195, the DBC hash)."""

    serial: str
    software_version: str
    dbc_hash: int

    @classmethod
    def of(cls, dbc: Dbc, serial: str) -> Identity:
        try:
            version = importlib.metadata.version("hevhil")
        except importlib.metadata.PackageNotFoundError:
            version = "not installed"
        return cls(serial, version, dbc.hash32)


def _length(request: bytes, expected: int) -> None:
    if len(request) != expected:
        raise Refused(Nrc.INCORRECT_LENGTH, f"expected {expected} bytes, got {len(request)}")


def _subfunction(request: bytes) -> int:
    if len(request) < 2:
        raise Refused(Nrc.INCORRECT_LENGTH, "no sub-function")
    return request[1] & ~SUPPRESS_POSITIVE


class UdsServer:
    """One ECU's diagnostic server; not thread-safe: the transport serialises requests."""

    def __init__(self, catalog: Catalog, identity: Identity, live: LiveBoard,
                 memory: FaultMemory, calibration: Calibration, security: SecurityAccess,
                 s3_s: float = S3_SERVER_S) -> None:
        self.catalog, self.identity, self.live = catalog, identity, live
        self.memory, self.calibration, self.security = memory, calibration, security
        self.s3_s = s3_s
        self.session = Session.DEFAULT
        self.counts: Counter[str] = Counter()  # answers by kind: positive, suppressed, NRC names
        self._last_request = 0.0
        self._reset: int | None = None
        self._services: dict[int, tuple[Callable[[bytes, float], bytes], frozenset[Session]]] = {
            0x10: (self._session_control, BOTH), 0x3E: (self._tester_present, BOTH),
            0x22: (self._read_data, BOTH), 0x2E: (self._write_data, EXTENDED_ONLY),
            0x27: (self._security_access, EXTENDED_ONLY), 0x19: (self._read_dtc, BOTH),
            0x14: (self._clear_dtc, BOTH), 0x11: (self._ecu_reset, BOTH)}
        self._static: dict[str, Callable[[], float | int | str]] = {
            "active_session": lambda: int(self.session),
            "ecu_serial": lambda: identity.serial,
            "software_version": lambda: identity.software_version,
            "dbc_hash": lambda: identity.dbc_hash}

    def handle(self, request: bytes, now: float, functional: bool = False) -> bytes | None:
        """The response to one request received at `now` (seconds, any monotonic origin),
        or None where the standard says nothing is sent."""
        self._expire_session(now)
        request = bytes(request)
        sid = request[0] if request else 0
        response: bytes | None
        try:
            response = self._dispatch(request, now)
            kind = "positive" if response is not None else "suppressed"
        except Refused as refused:
            response, kind = bytes([NEGATIVE, sid, refused.code]), refused.code.name
            if functional and refused.code in SUPPRESSED_WHEN_FUNCTIONAL:
                response, kind = None, "suppressed"
        except Exception:  # noqa: BLE001 - a bug must not silence the ECU: the standard's answer
            response, kind = bytes([NEGATIVE, sid, Nrc.GENERAL_REJECT]), "internal_error"
        self.counts[kind] += 1
        self._last_request = now  # S3 restarts when a request has been answered
        return response

    def take_reset(self) -> int | None:
        """The reset type an ECUReset asked for since the last call (once), else None."""
        reset, self._reset = self._reset, None
        return reset

    def _dispatch(self, request: bytes, now: float) -> bytes | None:
        if not request:
            raise Refused(Nrc.INCORRECT_LENGTH, "empty request")
        service = self._services.get(request[0])
        if service is None:
            raise Refused(Nrc.SERVICE_NOT_SUPPORTED)
        handler, sessions = service
        if self.session not in sessions:
            raise Refused(Nrc.SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION)
        response = handler(request, now)
        suppress = request[0] in (0x10, 0x11, 0x27, 0x3E) and len(request) > 1 \
            and request[1] & SUPPRESS_POSITIVE
        return None if suppress else response

    def _expire_session(self, now: float) -> None:
        if self.session != Session.DEFAULT and now - self._last_request > self.s3_s:
            self._enter(Session.DEFAULT)

    def _enter(self, session: Session) -> None:
        self.session = session
        self.security.lock()  # every session transition relocks (ISO 14229-1 9.2)

    # -- the services -----------------------------------------------------------------------
    def _session_control(self, request: bytes, now: float) -> bytes:
        sub = _subfunction(request)
        if sub not in set(Session):
            raise Refused(Nrc.SUBFUNCTION_NOT_SUPPORTED, f"session 0x{sub:02X}")
        _length(request, 2)
        self._enter(Session(sub))
        timing = round(P2_SERVER_S * 1000).to_bytes(2, "big") + \
            round(P2_STAR_SERVER_S * 100).to_bytes(2, "big")
        return bytes([0x50, sub]) + timing

    def _tester_present(self, request: bytes, now: float) -> bytes:
        if _subfunction(request) != 0:
            raise Refused(Nrc.SUBFUNCTION_NOT_SUPPORTED)
        _length(request, 2)
        return bytes([0x7E, 0x00])

    def _read_data(self, request: bytes, now: float) -> bytes:
        if len(request) < 3 or len(request) % 2 == 0:
            raise Refused(Nrc.INCORRECT_LENGTH, "expected 0x22 and 2 bytes per DID")
        out = bytearray([0x62])
        for i in range(1, len(request), 2):
            did = self.catalog.dids.get(int.from_bytes(request[i:i + 2], "big"))
            if did is not None and did.live:
                out += request[i:i + 2] + did.encode(self._value(did), saturate=True)
        if len(out) == 1:
            raise Refused(Nrc.REQUEST_OUT_OF_RANGE, "no DID this ECU has")
        if len(out) > MAX_RESPONSE:
            raise Refused(Nrc.RESPONSE_TOO_LONG)
        return bytes(out)

    def _value(self, did: Did) -> float | int | str:
        if did.name in self._static:
            return self._static[did.name]()
        if did.writable:
            return self.calibration.value(did.name)
        live = self.live.latest()
        if live is None:
            raise Refused(Nrc.CONDITIONS_NOT_CORRECT, "no control step has run yet")
        return READERS[did.name](live)

    def _write_data(self, request: bytes, now: float) -> bytes:
        if len(request) < 4:
            raise Refused(Nrc.INCORRECT_LENGTH, "expected 0x2E, a DID and its data")
        did = self.catalog.dids.get(int.from_bytes(request[1:3], "big"))
        if did is None or not did.writable:
            raise Refused(Nrc.REQUEST_OUT_OF_RANGE, "not a writable DID")
        if not self.security.unlocked:
            raise Refused(Nrc.SECURITY_ACCESS_DENIED)
        _length(request, 3 + did.length)
        live = self.live.latest()
        value = float(did.decode(request[3:]))
        self.calibration.write(did, value, live is not None and live.clutch_slipping)
        return bytes([0x6E]) + request[1:3]

    def _security_access(self, request: bytes, now: float) -> bytes:
        sub = _subfunction(request)
        if sub == LEVEL:
            _length(request, 2)
            return bytes([0x67, sub]) + self.security.request_seed(now)
        if sub == LEVEL + 1:
            _length(request, 2 + KEY_LENGTH)
            self.security.send_key(request[2:], now)
            return bytes([0x67, sub])
        raise Refused(Nrc.SUBFUNCTION_NOT_SUPPORTED, f"security level sub-function 0x{sub:02X}")

    def _read_dtc(self, request: bytes, now: float) -> bytes:
        if len(request) < 2:
            raise Refused(Nrc.INCORRECT_LENGTH, "no sub-function")
        sub = request[1]
        reports = {0x01: (3, self._dtc_count), 0x02: (3, self._dtc_list),
                   0x04: (6, self._dtc_snapshots), 0x06: (6, self._dtc_extended)}
        if sub not in reports:
            raise Refused(Nrc.SUBFUNCTION_NOT_SUPPORTED, f"report type 0x{sub:02X}")
        length, report = reports[sub]
        _length(request, length)
        return bytes([0x59, sub]) + report(request[2:])

    def _dtc_count(self, args: bytes) -> bytes:
        count = len(self.memory.matching(args[0]))
        return bytes([dtcs.AVAILABILITY_MASK, DTC_FORMAT_ISO14229]) + count.to_bytes(2, "big")

    def _dtc_list(self, args: bytes) -> bytes:
        out = bytearray([dtcs.AVAILABILITY_MASK])
        for code, status in self.memory.matching(args[0]):
            out += code.to_bytes(3, "big") + bytes([status])
        return bytes(out)

    def _known_dtc(self, args: bytes) -> int:
        code = int.from_bytes(args[:3], "big")
        if code not in self.memory.codes:
            raise Refused(Nrc.REQUEST_OUT_OF_RANGE, f"no DTC {dtcs.dtc_text(code)}")
        return code

    def _dtc_snapshots(self, args: bytes) -> bytes:
        code, record = self._known_dtc(args), args[3]
        if record not in (dtcs.SNAPSHOT_FIRST, dtcs.SNAPSHOT_LATEST, 0xFF):
            raise Refused(Nrc.REQUEST_OUT_OF_RANGE, f"snapshot record 0x{record:02X}")
        out = bytearray(args[:3]) + bytes([self.memory.status(code)])
        for number, snapshot in sorted(self.memory.snapshots(code).items()):
            if record in (0xFF, number):
                out += bytes([number, len(dtcs.SNAPSHOT_DIDS)])
                for name in dtcs.SNAPSHOT_DIDS:
                    did = self.catalog.by_name(name)
                    value = SNAPSHOT_VALUES[name](snapshot)
                    out += did.number.to_bytes(2, "big") + did.encode(value, saturate=True)
        return bytes(out)

    def _dtc_extended(self, args: bytes) -> bytes:
        code, record = self._known_dtc(args), args[3]
        if record not in (dtcs.OCCURRENCE_RECORD, 0xFF):
            raise Refused(Nrc.REQUEST_OUT_OF_RANGE, f"extended data record 0x{record:02X}")
        return bytes(args[:3]) + bytes([self.memory.status(code), dtcs.OCCURRENCE_RECORD,
                                        self.memory.occurrences(code)])

    def _clear_dtc(self, request: bytes, now: float) -> bytes:
        _length(request, 4)
        group = int.from_bytes(request[1:4], "big")
        if not self.memory.clear(group):
            raise Refused(Nrc.REQUEST_OUT_OF_RANGE, f"no DTC group 0x{group:06X}")
        return bytes([0x54])

    def _ecu_reset(self, request: bytes, now: float) -> bytes:
        sub = _subfunction(request)
        if sub not in (HARD_RESET, SOFT_RESET):
            raise Refused(Nrc.SUBFUNCTION_NOT_SUPPORTED, f"reset type 0x{sub:02X}")
        _length(request, 2)
        live = self.live.latest()
        if live is not None and live.clutch_slipping:
            raise Refused(Nrc.CONDITIONS_NOT_CORRECT, "the clutch is slipping")
        self._enter(Session.DEFAULT)
        # Writes live in RAM: the restarted ECU logic builds its controllers from the
        # configuration again, so the configured values are what 0x22 reads from now on.
        self.calibration.restore()
        self._reset = sub
        return bytes([0x51, sub])
