"""The ECU's diagnostic trouble codes, derived from the DBC, and the ISO 14229 status byte.

A DTC is three bytes in the ISO 14229-1 format: a two-byte SAE J2012 code and a failure type
byte (FTB). Communication faults are per received message, and the code reads as the message's
CAN ID: U1 followed by the three hex digits of the 11-bit ID (U1 is the manufacturer range of
network codes), with the J2012-DA failure type of the check that failed. So PLANT_Speeds
(0x0B1) timing out is U10B1-87 "missing message", and a table of codes needs no hand list: a
DBC with other messages gets other codes. The faults of the ECU itself have fixed codes in the
manufacturer powertrain range.
"""

from __future__ import annotations

from dataclasses import dataclass

from hevhil.protocol.dbc import Dbc

# SAE J2012-DA failure types of bus signal / message failures (category 8).
FTB_INVALID_DATA = 0x81  # invalid serial data received
FTB_COUNTER = 0x82  # alive / sequence counter incorrect or not updated
FTB_CRC = 0x83  # value of signal protection calculation incorrect
FTB_MISSING = 0x87  # missing message
MESSAGE_CHECKS = ((FTB_MISSING, "timeout", "no valid frame for 3 cycle times"),
                  (FTB_CRC, "crc", "E2E CRC wrong (bit error, or another data ID)"),
                  (FTB_COUNTER, "counter", "E2E alive counter repeated or out of sequence"))
DBC_HASH_SIGNAL = "DbcHash"  # the heartbeat signal the DBC identity check compares
SAFE_STATE = 0x1A0000  # P1A00-00
LOOP_OVERRUNS = 0x1A0100  # P1A01-00

# ISO 14229-1 DTC status bits.
TEST_FAILED = 0x01
TEST_FAILED_THIS_OPERATION_CYCLE = 0x02
PENDING = 0x04
CONFIRMED = 0x08
TEST_NOT_COMPLETED_SINCE_LAST_CLEAR = 0x10
TEST_FAILED_SINCE_LAST_CLEAR = 0x20
TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE = 0x40
WARNING_INDICATOR_REQUESTED = 0x80
STATUS_NAMES = ("testFailed", "testFailedThisOperationCycle", "pendingDTC", "confirmedDTC",
                "testNotCompletedSinceLastClear", "testFailedSinceLastClear",
                "testNotCompletedThisOperationCycle", "warningIndicatorRequested")
# Every bit but the warning indicator: no fault of this ECU lights a lamp.
AVAILABILITY_MASK = 0x7F
# What a tester lists by default: every DTC that failed since the last clear.
FAILED_MASK = TEST_FAILED | PENDING | CONFIRMED | TEST_FAILED_SINCE_LAST_CLEAR
STATUS_AFTER_CLEAR = TEST_NOT_COMPLETED_SINCE_LAST_CLEAR | TEST_NOT_COMPLETED_THIS_OPERATION_CYCLE
ALL_DTCS = 0xFFFFFF  # groupOfDTC of ClearDiagnosticInformation: every DTC

# Snapshot records (0x19 0x04) and the extended data record (0x19 0x06) the ECU keeps.
SNAPSHOT_FIRST = 0x01  # at the first failure since the last clear
SNAPSHOT_LATEST = 0x02  # at the most recent failure
SNAPSHOT_DIDS = ("ecu_time", "mode", "vehicle_speed", "message_id")
OCCURRENCE_RECORD = 0x01  # one byte: failures since the last clear, saturating at 255


@dataclass(frozen=True)
class DtcDef:
    """One DTC the ECU can set: its code, a name, what it means, the message it concerns."""

    code: int
    name: str
    meaning: str
    message_id: int | None = None

    @property
    def text(self) -> str:
        return dtc_text(self.code)


def dtc_text(code: int) -> str:
    """The three bytes as SAE J2012 prints them with the failure type: U10B1-87."""
    high = code >> 8
    letter = "PCBU"[high >> 14]
    return f"{letter}{(high >> 12) & 0x3}{high & 0xFFF:03X}-{code & 0xFF:02X}"


def message_code(frame_id: int, failure_type: int) -> int:
    """U1 + the 11-bit CAN ID in three hex digits, and the failure type byte."""
    if not 0 <= frame_id <= 0x7FF:
        raise ValueError(f"CAN ID 0x{frame_id:X} is not an 11-bit ID")
    return ((0b11 << 14 | 1 << 12 | frame_id) << 8) | failure_type


def dtc_table(dbc: Dbc, node: str = "ECU") -> tuple[DtcDef, ...]:
    """Every DTC of `node`: three per message it receives, the DBC identity, its own two."""
    table = []
    for message in dbc.received_by(node):
        for failure_type, check, meaning in MESSAGE_CHECKS:
            table.append(DtcDef(message_code(message.frame_id, failure_type),
                                f"{message.name}.{check}", f"{message.name}: {meaning}",
                                message.frame_id))
        if any(signal.name == DBC_HASH_SIGNAL for signal in message.signals):
            table.append(DtcDef(message_code(message.frame_id, FTB_INVALID_DATA),
                                "dbc_mismatch", f"{message.name}.{DBC_HASH_SIGNAL} is not "
                                "the hash of this ECU's DBC: refusing to actuate",
                                message.frame_id))
    table.append(DtcDef(SAFE_STATE, "safe_state", "ECU in its safe state after running: "
                        "plant data missing or invalid (zero torque, clutch open)"))
    table.append(DtcDef(LOOP_OVERRUNS, "loop_overruns", "control loop overruns above the "
                        "threshold in one monitoring window"))
    return tuple(table)


def status_names(status: int) -> list[str]:
    return [name for bit, name in enumerate(STATUS_NAMES) if status & (1 << bit)]
