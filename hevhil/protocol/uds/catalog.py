"""ISO-TP addressing, UDS timing, the data identifiers (DIDs) and the DTCs of the bench ECU.

The diagnostic CAN IDs are not DBC messages: every DBC message carries the E2E CRC, an alive
counter and a cycle time, and the loader, the codec, the monitor and the bus-load table rely on
that. ISO-TP frames have none of these, so the IDs are stated here, once, and the README's
diagnostics table and `python -m hevhil.tools.busload` read them from here.

Each DID is coded as a real ECU codes it: ASCII padded with spaces to a fixed length, or a
big-endian unsigned/signed integer with a scale (physical = raw * scale), so a reader of
several DIDs in one request can split the answer. The case and the mode carry the raw values
of the DBC's own signals (ECU_Status.Case, ECU_Command.DriveMode), and their names come from
the DBC's value tables.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field

from hevhil.errors import ConfigError
from hevhil.protocol.dbc import Dbc
from hevhil.protocol.uds.dtcs import DtcDef, dtc_table

# ISO 15765-4 11-bit normal addressing: the first ECU answers on its request ID + 8.
PHYSICAL_REQUEST_ID = 0x7E0
FUNCTIONAL_REQUEST_ID = 0x7DF
RESPONSE_ID = PHYSICAL_REQUEST_ID + 8
SERVER_RECEIVE_IDS = (PHYSICAL_REQUEST_ID, FUNCTIONAL_REQUEST_ID)
# Both ends pad every frame to 8 bytes (ISO 15765-2's optional padding, as most ECUs do), so a
# diagnostic frame is as long on the wire as the bus-load table counts it.
ISOTP_PARAMS = {"tx_data_min_length": 8, "tx_padding": 0xCC, "stmin": 0, "blocksize": 0}

P2_SERVER_S = 0.050  # answer (or a pending NRC) within this: ISO 14229-2 default
P2_STAR_SERVER_S = 5.0  # after a responsePending NRC
S3_SERVER_S = 5.0  # a non-default session without requests falls back to default


class Session(enum.IntEnum):
    DEFAULT = 0x01
    EXTENDED = 0x03


@dataclass(frozen=True)
class Did:
    """One data identifier: its number, name and coding; `limits` makes it writable."""

    number: int
    name: str
    coding: str  # "ascii", "uint" or "sint"
    length: int  # bytes
    scale: float = 1.0
    unit: str = ""
    meaning: str = ""
    choices: Mapping[int, str] = field(default_factory=dict)
    limits: tuple[float, float] | None = None  # physical min, max of a calibration write
    live: bool = True  # readable with 0x22 (False: only inside DTC snapshots)

    @property
    def writable(self) -> bool:
        return self.limits is not None

    @property
    def label(self) -> str:
        return f"{self.number:04X} {self.name}"

    def _raw_range(self) -> tuple[int, int]:
        bits = 8 * self.length
        return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if self.coding == "sint" \
            else (0, (1 << bits) - 1)

    def encode(self, value: float | int | str, saturate: bool = False) -> bytes:
        """The DID's bytes for a physical value; out of its coding: ValueError (or clamped)."""
        if self.coding == "ascii":
            text = str(value).encode("ascii", "replace")[: self.length]
            return text.ljust(self.length, b" ")
        raw = round(float(value) / self.scale)
        low, high = self._raw_range()
        if not low <= raw <= high:
            if not saturate:
                raise ValueError(f"DID {self.label}: {value} does not fit its coding "
                                 f"({self.length}-byte {self.coding}, scale {self.scale:g}: "
                                 f"{low * self.scale:g} to {high * self.scale:g})")
            raw = min(max(raw, low), high)
        return raw.to_bytes(self.length, "big", signed=self.coding == "sint")

    def decode(self, data: bytes) -> float | int | str:
        if len(data) != self.length:
            raise ValueError(f"DID {self.label}: expected {self.length} bytes, got {len(data)}")
        if self.coding == "ascii":
            return data.decode("ascii", "replace").rstrip(" \x00")
        raw = int.from_bytes(data, "big", signed=self.coding == "sint")
        return raw if self.scale == 1 else raw * self.scale

    def text(self, value: float | int | str) -> str:
        """A value as a tester prints it: the value-table name, or the number and unit."""
        if isinstance(value, str):
            return value
        if self.choices:
            return f"{value} ({self.choices.get(int(value), 'unknown')})"
        digits = max(0, len(f"{self.scale:g}".partition(".")[2]))
        number = f"{value:.{digits}f}" if isinstance(value, float) else str(value)
        return f"{number} {self.unit}".rstrip()


# (number, name, coding, length, scale, unit, meaning); the two value-table DIDs follow below.
STANDARD_DIDS = (
    (0xF186, "active_session", "uint", 1, 1, "", "ISO 14229: 1 default, 3 extended"),
    (0xF18C, "ecu_serial", "ascii", 20, 1, "", "ISO 14229: the node's instance id"),
    (0xF195, "software_version", "ascii", 20, 1, "", "ISO 14229: hevhil's package version"),
)
LIVE_DIDS = (
    (0xFD00, "dbc_hash", "uint", 4, 1, "", "first 32 bits of the SHA-256 of the ECU's DBC"),
    (0xFD03, "sliding_surface", "sint", 4, 0.001, "rad/s", "the motor law's sliding variable s"),
    (0xFD04, "fuzzy_kp", "uint", 4, 0.001, "Nm s/rad", "the fuzzy PI's current Kp"),
    (0xFD05, "fuzzy_ki", "uint", 4, 0.001, "Nm/rad", "the fuzzy PI's current Ki"),
    (0xFD06, "lateness_p99", "uint", 4, 1, "us", "control loop lateness, 99th percentile"),
    (0xFD07, "overruns", "uint", 4, 1, "", "control steps later than one period"),
    (0xFD10, "ecu_time", "uint", 4, 0.001, "s", "the ECU's step time"),
    (0xFD11, "vehicle_speed", "uint", 2, 0.01, "km/h", "PLANT_Speeds.VehicleSpeed as last used"),
)
SNAPSHOT_ONLY_DIDS = (
    (0xFD12, "message_id", "uint", 2, 1, "", "CAN ID of the message a DTC concerns (0xFFFF: none)"),
)
# The DBC signals whose raw values and value tables the case and mode DIDs carry.
VALUE_TABLE_DIDS = (
    (0xFD01, "case", "ECU_Status", "Case", "the controller case (DBC Case value table)"),
    (0xFD02, "mode", "ECU_Command", "DriveMode", "the mode manager's state (DBC DriveMode)"),
)
# Guarded calibration: (number, name, scale, unit, min, max). Names are the controller
# parameters of the paper's laws: Eq. 13's switching gain chi and surface gain k, Eq. 14's
# boundary layer sigma, Eq. 22-23's Kp and Ki ranges.
CALIBRATION_DIDS = (
    (0xFD20, "smc.k", 0.001, "", 0.001, 1000.0),
    (0xFD21, "smc.chi", 0.001, "Nm", 0.0, 2000.0),
    (0xFD22, "smc.sigma", 0.001, "rad/s", 0.001, 100.0),
    (0xFD23, "fuzzy_pi.kp_min", 0.001, "Nm s/rad", 0.0, 1000.0),
    (0xFD24, "fuzzy_pi.kp_max", 0.001, "Nm s/rad", 0.0, 1000.0),
    (0xFD25, "fuzzy_pi.ki_min", 0.001, "Nm/rad", 0.0, 10000.0),
    (0xFD26, "fuzzy_pi.ki_max", 0.001, "Nm/rad", 0.0, 10000.0),
)
# Pairs a write must keep ordered (a range whose minimum passes its maximum is refused).
ORDERED_PAIRS = (("fuzzy_pi.kp_min", "fuzzy_pi.kp_max"), ("fuzzy_pi.ki_min", "fuzzy_pi.ki_max"))
MESSAGE_NONE = 0xFFFF


@dataclass(frozen=True)
class Catalog:
    """Every DID and DTC of the bench ECU; built from the DBC the node loaded."""

    dids: Mapping[int, Did]
    message_names: Mapping[int, str]  # CAN ID -> DBC message name, for snapshots
    dtcs: Mapping[int, DtcDef]  # by code

    def by_name(self, name: str) -> Did:
        for did in self.dids.values():
            if did.name == name:
                return did
        raise KeyError(name)

    @property
    def writable(self) -> tuple[Did, ...]:
        return tuple(d for d in self.dids.values() if d.writable)

    def parse(self, text: str) -> Did:
        """A DID given as a name (`mode`), hex (`F195`, `0xF195`); ConfigError lists them."""
        try:
            return self.by_name(text)
        except KeyError:
            pass
        try:
            return self.dids[int(text, 16)]
        except (ValueError, KeyError):
            names = ", ".join(f"{d.number:04X} {d.name}" for d in self.dids.values())
            raise ConfigError(f"unknown DID {text!r} (expected a name or number of: "
                              f"{names})") from None


def _row(number: int, name: str, coding: str, length: int, scale: float, unit: str,
         meaning: str, live: bool = True) -> Did:
    return Did(number, name, coding, length, scale, unit, meaning, live=live)


def build_catalog(dbc: Dbc) -> Catalog:
    """The DID table, with the case and mode names from `dbc`'s value tables."""
    dids = [_row(*row) for row in STANDARD_DIDS + LIVE_DIDS]
    dids += [_row(*row, live=False) for row in SNAPSHOT_ONLY_DIDS]
    for number, name, message, signal_name, meaning in VALUE_TABLE_DIDS:
        signal = dbc.message(message).get_signal_by_name(signal_name)
        choices = {int(k): str(v) for k, v in (signal.choices or {}).items()}
        dids.append(Did(number, name, "uint", (signal.length + 7) // 8, meaning=meaning,
                        choices=choices))
    for number, name, scale, unit, low, high in CALIBRATION_DIDS:
        dids.append(Did(number, name, "uint", 4, scale, unit, "calibration (extended session, "
                        "security access)", limits=(low, high)))
    table = {did.number: did for did in sorted(dids, key=lambda d: d.number)}
    return Catalog(table, {m.frame_id: m.name for m in dbc.db.messages},
                   {dtc.code: dtc for dtc in dtc_table(dbc)})
