"""ISO 14229-1 negative response codes, and the exception a service raises to send one.

udsoncan names these too, but it is a tester library and an optional dependency: the server
core needs only the numbers, so it keeps its own short list of the codes it sends.
"""

from __future__ import annotations

import enum


class Nrc(enum.IntEnum):
    GENERAL_REJECT = 0x10
    SERVICE_NOT_SUPPORTED = 0x11
    SUBFUNCTION_NOT_SUPPORTED = 0x12
    INCORRECT_LENGTH = 0x13
    RESPONSE_TOO_LONG = 0x14
    CONDITIONS_NOT_CORRECT = 0x22
    REQUEST_SEQUENCE_ERROR = 0x24
    REQUEST_OUT_OF_RANGE = 0x31
    SECURITY_ACCESS_DENIED = 0x33
    INVALID_KEY = 0x35
    EXCEEDED_NUMBER_OF_ATTEMPTS = 0x36
    REQUIRED_TIME_DELAY_NOT_EXPIRED = 0x37
    SUBFUNCTION_NOT_SUPPORTED_IN_ACTIVE_SESSION = 0x7E
    SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION = 0x7F


# ISO 14229-1 (7.5): to a functionally addressed request the server stays silent rather than
# say these, so that one tester asking every ECU is not flooded by the ECUs it did not mean.
SUPPRESSED_WHEN_FUNCTIONAL = frozenset({
    Nrc.SERVICE_NOT_SUPPORTED, Nrc.SUBFUNCTION_NOT_SUPPORTED, Nrc.REQUEST_OUT_OF_RANGE,
    Nrc.SUBFUNCTION_NOT_SUPPORTED_IN_ACTIVE_SESSION, Nrc.SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION})


class Refused(Exception):
    """A request the server answers with a negative response `code`."""

    def __init__(self, code: Nrc, why: str = "") -> None:
        super().__init__(f"{code.name} (0x{code:02X}){': ' + why if why else ''}")
        self.code = code
