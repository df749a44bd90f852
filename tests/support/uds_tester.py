"""The ecosystem's tester, as the UDS tests use it: udsoncan's client over can-isotp on a
python-can bus the test opened, physical addressing 0x7E0 -> 0x7E8, the SecurityAccess key
computed with hmac from the secret the ECU was given (the first 4 bytes of
HMAC-SHA256(secret, seed), as the docs' diagnostics section says)."""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import can
import isotp
import udsoncan
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection


def key_for(secret: bytes):
    """udsoncan's security_algo for `secret`."""
    def key(level: int, seed: bytes, params: Any) -> bytes:
        return hmac.new(secret, bytes(seed), hashlib.sha256).digest()[:4]
    return key


@contextmanager
def open_tester(bus: can.BusABC, codecs: Mapping[int, Any], secret: bytes, answer_s: float,
           isotp_params: Mapping[str, Any] | None = None,
           **settings: Any) -> Iterator[Client]:
    """An open udsoncan Client on `bus` (shut down with it afterwards); `settings` go on top
    of udsoncan's defaults and ours (the codecs, `answer_s` as every bound, the key)."""
    notifier = can.Notifier(bus, [], timeout=0.05)
    address = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=0x7E0, rxid=0x7E8)
    stack = isotp.NotifierBasedCanStack(bus, notifier, address=address,
                                        params={"tx_padding": 0xCC, "blocksize": 0,
                                                **(isotp_params or {})})
    config = dict(udsoncan.configs.default_client_config)
    config.update(data_identifiers=codecs, request_timeout=answer_s, p2_timeout=answer_s,
                  use_server_timing=False, security_algo=key_for(secret), **settings)
    client = Client(PythonIsoTpConnection(stack), config=config)
    client.open()
    try:
        yield client
    finally:
        client.close()
        notifier.stop()
        bus.shutdown()
