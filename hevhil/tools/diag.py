"""`hevhil diag`: a UDS tester for the bench ECU, built on udsoncan over can-isotp.

    hevhil diag read-dtc [--mask 0x2D] [bus flags]     DTCs with status, snapshots, occurrences
    hevhil diag read DID...                           live values (names or hex: mode, F195)
    hevhil diag write DID VALUE                       calibration: extended session, security
                                                      access, then the write
    hevhil diag clear-dtc | session extended | reset [--soft]

The bus flags and --json, --timeout, --dbc, --uds-secret-file go before or after the action.
The DIDs and DTCs are decoded with hevhil.protocol.uds, the description the ECU serves from.
`--json`
prints the answers as JSON. The ECU refusing is one line naming the request and the negative
response code, and so is an ECU that does not answer within --timeout; both exit with 1.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from hevhil.canio import live_runs
from hevhil.canio.bus import add_bus_arguments, open_bus
from hevhil.errors import ConfigError, HevhilError
from hevhil.protocol.dbc import load_dbc
from hevhil.protocol.uds import dtcs
from hevhil.protocol.uds.catalog import (
    ISOTP_PARAMS,
    PHYSICAL_REQUEST_ID,
    RESPONSE_ID,
    Catalog,
    Did,
    Session,
    build_catalog,
)
from hevhil.protocol.uds.security import LEVEL, add_secret_argument, key_for, resolve_secret
from hevhil.runtime.node_cli import seconds

EXIT_REFUSED = 1
ANSWER_S = 2.0  # the default bound on each answer: P2 is 50 ms, a busy host stalls longer
_QUIET_LOGGERS = ("UdsClient", "Connection", "isotp")  # udsoncan logs what we print ourselves


class DiagUnavailable(HevhilError):
    """udsoncan or can-isotp is not installed."""


def _import_client() -> tuple[Any, Any]:
    try:
        import isotp
        import udsoncan
        import udsoncan.client
        import udsoncan.connections
    except ImportError as exc:
        raise DiagUnavailable(f"hevhil diag needs udsoncan and can-isotp ({exc.name} is "
                              "missing): pip install 'hevhil[diag]'") from None
    return udsoncan, isotp


def _mask(text: str) -> int:
    try:
        value = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a status mask such as 0x2D, got {text!r}") from None
    if not 0 < value <= 0xFF:
        raise argparse.ArgumentTypeError(f"a status mask is 0x01..0xFF, got {text}")
    return value


def _options(parser: argparse.ArgumentParser, given_only: bool = False) -> None:
    """The tester's options; `given_only`: each defaults to "not given" (argparse.SUPPRESS)."""
    add_bus_arguments(parser)
    parser.add_argument("--dbc", metavar="FILE", help="the ECU's DBC (default: the shipped one)")
    parser.add_argument("--timeout", type=seconds, metavar="S",
                        default=argparse.SUPPRESS if given_only else ANSWER_S,
                        help=f"wait this long for each answer (default: {ANSWER_S})")
    parser.add_argument("--json", action="store_true", help="print the answers as JSON")
    add_secret_argument(parser)


def add_diag_arguments(parser: argparse.ArgumentParser) -> None:
    _options(parser)
    # The same options after the action too: python-can's --bus-kwargs takes every word up
    # to the next flag, so `--bus-kwargs port=N read F195` would swallow the action. There
    # they default to "not given", so they never undo one given before the action.
    again = argparse.ArgumentParser(add_help=False, argument_default=argparse.SUPPRESS)
    _options(again, given_only=True)
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True,
                                    help="what to ask the ECU (ACTION --help for its own)")
    add = functools.partial(actions.add_parser, parents=[again])
    dtc = add("read-dtc", help="DTCs by status mask, with snapshots")
    dtc.add_argument("--mask", type=_mask, default=dtcs.FAILED_MASK,
                     help="status mask (default: 0x%(default)02X, failed since the last clear)")
    add("clear-dtc", help="clear the fault memory (0x14)")
    read = add("read", help="read DIDs (0x22)")
    read.add_argument("dids", nargs="+", metavar="DID",
                      help="DIDs by name or hex number (mode, F195, smc.chi ...)")
    write = add("write", help="write a calibration DID (0x10, 0x27, 0x2E)")
    write.add_argument("did", metavar="DID", help="a writable calibration DID (name or hex)")
    write.add_argument("value", type=float, metavar="VALUE",
                       help="the new value, in the DID's unit")
    session = add("session", help="change the diagnostic session (0x10)")
    session.add_argument("session", choices=("default", "extended"), help="the session")
    reset = add("reset", help="restart the ECU logic (0x11)")
    reset.add_argument("--soft", action="store_true", help="soft reset instead of hard")


def _codecs(udsoncan: Any, catalog: Catalog) -> dict[int, Any]:
    class Codec(udsoncan.DidCodec):  # the catalog's coding, for udsoncan
        def __init__(self, did: Did) -> None:
            self.did = did

        def encode(self, value: Any) -> bytes:
            return self.did.encode(value)

        def decode(self, payload: bytes) -> Any:
            return self.did.decode(payload)

        def __len__(self) -> int:
            return self.did.length

    return {number: Codec(did) for number, did in catalog.dids.items()}


@contextmanager
def open_client(args: argparse.Namespace, catalog: Catalog, announce: bool = True
                ) -> Iterator[Any]:
    """udsoncan's client on a bus of its own, from `args`' bus flags, --timeout (each answer)
    and --uds-secret-file; `announce`: say the bus on stderr (the dashboard asks quietly)."""
    import can
    udsoncan, isotp = _import_client()
    secret = resolve_secret(args.uds_secret_file)
    config = dict(udsoncan.configs.default_client_config)
    config.update(data_identifiers=_codecs(udsoncan, catalog), request_timeout=args.timeout,
                  p2_timeout=args.timeout, use_server_timing=False, extended_data_size=1,
                  security_algo=lambda level, seed, params: key_for(secret.value, seed))
    for name in _QUIET_LOGGERS:  # no handler at all would fall back to logging.lastResort
        quiet = logging.getLogger(name)
        quiet.propagate = False
        if not quiet.handlers:
            quiet.addHandler(logging.NullHandler())
    live_runs.follow_announced(args, "diag")
    bus, description = open_bus(args, receive_ids=[RESPONSE_ID])
    args.bus_description = description  # for the line that says why no answer came
    if announce:
        print(f"hevhil diag: {description}", file=sys.stderr)
    notifier = can.Notifier(bus, [], timeout=0.1)  # stop() waits for one recv
    address = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=PHYSICAL_REQUEST_ID,
                            rxid=RESPONSE_ID)
    stack = isotp.NotifierBasedCanStack(bus, notifier, address=address, params=ISOTP_PARAMS)
    try:
        with udsoncan.client.Client(udsoncan.connections.PythonIsoTpConnection(stack),
                                    config=config) as client:
            yield client
    finally:
        notifier.stop()
        bus.shutdown()


# -- the actions: each returns (JSON-able result, text lines) ------------------------------------
Result = tuple[Any, list[str]]


def _read(client: Any, catalog: Catalog, args: argparse.Namespace) -> Result:
    dids = [catalog.parse(text) for text in args.dids]
    values = client.read_data_by_identifier([did.number for did in dids]).service_data.values
    rows = [{"did": f"{did.number:04X}", "name": did.name, "value": values[did.number],
             "unit": did.unit, "text": did.text(values[did.number])}
            for did in dids if did.number in values]
    return rows, [f"{row['did']} {row['name']}: {row['text']}" for row in rows]


def writable_did(catalog: Catalog, text: str, value: float) -> Did:
    """The DID named `text` if it is writable and `value` fits its coding, else ConfigError
    (checked before the bus opens; the limits are the ECU's to enforce, with an NRC)."""
    did = catalog.parse(text)
    if not did.writable:
        names = ", ".join(d.label for d in catalog.writable)
        raise ConfigError(f"DID {did.label} is not writable (writable: {names})")
    try:
        did.encode(value)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return did


def _writable(catalog: Catalog, args: argparse.Namespace) -> Did:
    return writable_did(catalog, args.did, args.value)


def calibrate(client: Any, did: Did, value: float) -> None:
    """A calibration write as the ECU asks for it: extended session, SecurityAccess, 0x2E."""
    client.change_session(Session.EXTENDED)
    client.unlock_security_access(LEVEL)
    client.write_data_by_identifier(did.number, value)


def _write(client: Any, catalog: Catalog, args: argparse.Namespace) -> Result:
    did = _writable(catalog, args)
    calibrate(client, did, args.value)
    line = (f"{did.label} <- {did.text(args.value)}: accepted, in effect from the ECU's next "
            "control step")
    return {"did": f"{did.number:04X}", "name": did.name, "value": args.value}, [line]


def _snapshot(catalog: Catalog, snapshots: list[Any]) -> dict[str, dict[str, Any]]:
    records: dict[str, dict[str, Any]] = {}
    names = {dtcs.SNAPSHOT_FIRST: "first", dtcs.SNAPSHOT_LATEST: "latest"}
    for snap in snapshots:
        did = catalog.dids[snap.did]
        record = records.setdefault(names.get(snap.record_number, str(snap.record_number)), {})
        record[did.name] = snap.data
    return records


def _snapshot_text(catalog: Catalog, record: dict[str, Any]) -> str:
    parts = []
    for name, value in record.items():
        if name == "message_id":
            message = catalog.message_names.get(int(value))
            parts.append(f"message {message} (0x{int(value):03X})" if message else "message none")
        else:
            parts.append(f"{name} {catalog.by_name(name).text(value)}")
    return ", ".join(parts)


def _read_dtc(client: Any, catalog: Catalog, args: argparse.Namespace) -> Result:
    found = client.get_dtc_by_status_mask(args.mask).service_data.dtcs
    rows, lines = [], []
    for dtc in found:
        known = catalog.dtcs.get(dtc.id)
        status = dtc.status.get_byte_as_int()
        snaps = client.get_dtc_snapshot_by_dtc_number(dtc.id, 0xFF).service_data.dtcs[0]
        extended = client.get_dtc_extended_data_by_dtc_number(
            dtc.id, dtcs.OCCURRENCE_RECORD).service_data.dtcs[0].extended_data
        occurrences = extended[0].raw_data[0] if extended else None
        row = {"dtc": dtcs.dtc_text(dtc.id), "code": dtc.id,
               "name": known.name if known else None,
               "meaning": known.meaning if known else None, "status": status,
               "status_bits": dtcs.status_names(status), "occurrences": occurrences,
               "snapshots": _snapshot(catalog, snaps.snapshots)}
        rows.append(row)
        lines.append(f"{row['dtc']} {row['name'] or 'unknown'}: {row['meaning'] or ''}".rstrip())
        lines.append(f"  status 0x{status:02X} {' '.join(row['status_bits'])}; "
                     f"occurrences {occurrences}")
        lines += [f"  {which}: {_snapshot_text(catalog, record)}"
                  for which, record in row["snapshots"].items()]
    return rows, lines or [f"no DTC with a status bit in 0x{args.mask:02X}"]


def _clear_dtc(client: Any, catalog: Catalog, args: argparse.Namespace) -> Result:
    client.clear_dtc(dtcs.ALL_DTCS)
    return {"cleared": True}, ["fault memory cleared"]


def _session(client: Any, catalog: Catalog, args: argparse.Namespace) -> Result:
    data = client.change_session(Session[args.session.upper()]).service_data
    p2_ms, p2_star_ms = (round(data.p2_server_max * 1000), round(data.p2_star_server_max * 1000))
    line = f"session {args.session} P2 {p2_ms} ms P2* {p2_star_ms} ms"
    return {"session": args.session, "p2_ms": p2_ms, "p2_star_ms": p2_star_ms}, [line]


def _reset(client: Any, catalog: Catalog, args: argparse.Namespace) -> Result:
    kind = "soft" if args.soft else "hard"
    client.ecu_reset(0x03 if args.soft else 0x01)
    return {"reset": kind}, [f"ECU reset ({kind}) accepted: the ECU logic restarts"]


ACTIONS: dict[str, Callable[[Any, Catalog, argparse.Namespace], Result]] = {
    "read": _read, "write": _write, "read-dtc": _read_dtc, "clear-dtc": _clear_dtc,
    "session": _session, "reset": _reset}


def run_diag(args: argparse.Namespace) -> int:
    _import_client()
    from udsoncan import exceptions as uds_errors

    catalog = build_catalog(load_dbc(args.dbc))
    # A DID the ECU does not have, or a value it cannot take, stops before the bus opens.
    for text in args.dids if args.action == "read" else ():
        catalog.parse(text)
    if args.action == "write":
        _writable(catalog, args)
    try:
        with open_client(args, catalog) as client:
            result, lines = ACTIONS[args.action](client, catalog, args)
    except uds_errors.NegativeResponseException as exc:
        code = exc.response.code
        print(f"hevhil diag: {args.action}: the ECU refused: {exc.response.code_name} "
              f"(0x{code:02X})", file=sys.stderr)
        return EXIT_REFUSED
    except uds_errors.TimeoutException as exc:
        silence = live_runs.Silence("diag", args, getattr(args, "bus_description", "the bus"),
                                    after_s=args.timeout)
        print(f"hevhil diag: {args.action}: {type(exc).__name__}: {exc}; "
              f"{silence.line().replace('nothing heard', 'no answer from the ECU', 1)}",
              file=sys.stderr)
        return EXIT_REFUSED
    except (uds_errors.InvalidResponseException, uds_errors.UnexpectedResponseException) as exc:
        print(f"hevhil diag: {args.action}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    print(json.dumps(result, indent=2) if args.json else "\n".join(lines))
    return 0
