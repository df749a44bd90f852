"""`--control`: the calibration panel's requests to the ECU, made with `hevhil diag`'s client.

The parameters are the DID catalogue's writable DIDs (hevhil.protocol.uds.catalog), with their
units and limits. `read()` reads them all in one ReadDataByIdentifier; `write(name, value)` is
`hevhil diag write`'s sequence (extended session, SecurityAccess with the secret from
--uds-secret-file or HEVHIL_UDS_SECRET, WriteDataByIdentifier), then reads the DID back. The
ECU's refusal comes back as one line with its negative response code in words.

The tester's bus handle is opened for one request and closed after it, so the dashboard sends
nothing unless asked. Requests go one at a time: two testers on the same request and response
IDs would take each other's answers. Each answer is waited for at most ANSWER_S, so without an
ECU a request ends in one line, never a hang.
"""

from __future__ import annotations

import argparse
import re
import threading
from collections.abc import Callable
from typing import Any, TypeVar

from hevhil.canio.live_runs import BUS_DESTS
from hevhil.errors import HevhilError
from hevhil.protocol.dbc import Dbc
from hevhil.protocol.uds.catalog import Did, build_catalog
from hevhil.protocol.uds.security import Secret, resolve_secret
from hevhil.tools.diag import ANSWER_S, calibrate, open_client, writable_did

T = TypeVar("T")


def tester_args(args: argparse.Namespace, answer_s: float = ANSWER_S) -> argparse.Namespace:
    """What `open_client` reads: the dashboard's bus, the secret file, the answer bound."""
    bus = {dest: getattr(args, dest, None) for dest in BUS_DESTS}
    return argparse.Namespace(**bus, timeout=answer_s,
                              uds_secret_file=getattr(args, "uds_secret_file", None))


def in_words(name: str) -> str:
    """udsoncan's CamelCase name of a code as words: RequestOutOfRange -> request out of range."""
    return re.sub(r"(?<!^)(?=[A-Z])", " ", name).lower()


def parameter(did: Did) -> dict[str, Any]:
    """One row of the panel: what the page needs to label, bound and step the field."""
    assert did.limits is not None
    low, high = did.limits
    return {"did": f"{did.number:04X}", "name": did.name, "unit": did.unit, "min": low,
            "max": high, "step": did.scale}


class CalibrationPanel:
    """The ECU's calibratable parameters, read and written over UDS on the dashboard's bus."""

    def __init__(self, args: argparse.Namespace, dbc: Dbc, answer_s: float = ANSWER_S) -> None:
        self.catalog = build_catalog(dbc)
        self.dids = self.catalog.writable
        self.tester = tester_args(args, answer_s)
        self.secret: Secret = resolve_secret(self.tester.uds_secret_file)  # bad file: at start
        self._one_at_a_time = threading.Lock()

    def parameters(self) -> list[dict[str, Any]]:
        return [parameter(did) for did in self.dids]

    def read(self) -> dict[str, Any]:
        """{"parameters": rows with "value" and "text" where the ECU answered, "error": line}."""
        numbers = [did.number for did in self.dids]
        values, error = self._ask("read", lambda client: client.read_data_by_identifier(
            numbers).service_data.values)
        rows = self.parameters()
        for row, did in zip(rows, self.dids, strict=True):
            if values is not None and did.number in values:
                row.update(value=values[did.number], text=did.text(values[did.number]))
        return {"parameters": rows, "error": error}

    def write(self, name: str, value: float) -> dict[str, Any]:
        """Write `value` to the DID `name` and read it back; ConfigError for a bad request
        (not writable, or outside the DID's coding), "error" for the ECU's refusal."""
        did = writable_did(self.catalog, name, value)

        def write_then_read(client: Any) -> Any:
            calibrate(client, did, value)
            return client.read_data_by_identifier_first(did.number)

        read_back, error = self._ask(f"write {did.name}", write_then_read)
        answer: dict[str, Any] = {"did": f"{did.number:04X}", "name": did.name,
                                  "written": value, "error": error}
        if read_back is not None:
            answer.update(value=read_back, text=did.text(read_back))
        return answer

    def _ask(self, what: str, request: Callable[[Any], T]) -> tuple[T | None, str | None]:
        """(the request's result, None), or (None, one line saying why there is none)."""
        try:
            from udsoncan import exceptions as uds_errors
        except ImportError:
            return None, f"{what}: calibration needs the diag extra: pip install 'hevhil[diag]'"
        try:
            with self._one_at_a_time, open_client(self.tester, self.catalog,
                                                  announce=False) as client:
                return request(client), None
        except uds_errors.NegativeResponseException as exc:
            response = exc.response
            service = response.service.get_name() if response.service else "the request"
            return None, (f"{what}: the ECU refused {service}: "
                          f"{in_words(response.code_name)} (NRC 0x{response.code:02X})")
        except uds_errors.TimeoutException:
            return None, (f"{what}: no answer from the ECU within {self.tester.timeout:g} s on "
                          f"{getattr(self.tester, 'bus_description', 'the bus')}: "
                          "is a run playing on this bus?")
        except (uds_errors.InvalidResponseException,
                uds_errors.UnexpectedResponseException) as exc:
            return None, f"{what}: {type(exc).__name__}: {exc}"
        except HevhilError as exc:
            return None, f"{what}: {exc}"
