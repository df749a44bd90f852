"""SecurityAccess's seed and key, and where the shared secret comes from.

The SecurityAccess seed is 4 random bytes; the key is the first 4 bytes of HMAC-SHA256(secret,
seed), so only a tester that holds the secret can answer, and a recorded seed/key pair does not
answer the next seed. The secret is resolved in one place, in this order: `--uds-secret-file FILE`
(its bytes, one trailing newline dropped), then the HEVHIL_UDS_SECRET environment variable, then a
bench default that is in this source file for anyone to read: the node says so at start.
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from hevhil.errors import ConfigError

LEVEL = 0x01  # requestSeed 0x01, sendKey 0x02: the one level this ECU has
SEED_LENGTH = 4
KEY_LENGTH = 4
ENVIRONMENT = "HEVHIL_UDS_SECRET"
BENCH_DEFAULT = b"hevhil bench default: not a secret"


def key_for(secret: bytes, seed: bytes) -> bytes:
    """The key that unlocks `seed`."""
    return hmac.new(secret, seed, hashlib.sha256).digest()[:KEY_LENGTH]


@dataclass(frozen=True)
class Secret:
    value: bytes
    source: str

    @property
    def insecure(self) -> bool:
        return self.value == BENCH_DEFAULT

    def describe(self) -> str:
        """One line for the start-up output."""
        if self.insecure:
            return (f"UDS security: the bench default secret (INSECURE: anyone with hevhil "
                    f"can unlock calibration; set --uds-secret-file or {ENVIRONMENT})")
        return f"UDS security: secret from {self.source}"


def add_secret_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--uds-secret-file", type=Path, metavar="FILE",
                        help=f"UDS SecurityAccess secret (default: ${ENVIRONMENT}, else an "
                             "insecure bench default)")


def resolve_secret(path: Path | None, environ: Mapping[str, str] = os.environ) -> Secret:
    """The secret from the file, else the environment, else the bench default."""
    if path is not None:
        try:
            raw = Path(path).read_bytes()
        except OSError as exc:
            raise ConfigError(f"--uds-secret-file {path}: cannot read: "
                              f"{exc.strerror or exc}") from None
        value = raw[:-1] if raw.endswith(b"\n") else raw
        value = value[:-1] if value.endswith(b"\r") else value
        if not value:
            raise ConfigError(f"--uds-secret-file {path}: the file is empty")
        return Secret(value, str(path))
    if environ.get(ENVIRONMENT):
        return Secret(environ[ENVIRONMENT].encode("utf-8"), ENVIRONMENT)
    return Secret(BENCH_DEFAULT, "the bench default")
