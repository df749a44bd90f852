"""SecurityAccess (0x27) on the server: seeds, keys, the attempt counter and the lock-out.

ISO 14229-1 (10.4): a wrong key is NRC 0x35 invalidKey until the attempts reach the limit;
the attempt that reaches it is NRC 0x36 exceededNumberOfAttempts and starts a delay, during
which a seed request is NRC 0x37 requiredTimeDelayNotExpired. A key without a seed before it
is NRC 0x24 requestSequenceError, and every seed is good for one key. Once unlocked, a seed
request answers an all-zero seed. The attempt counter and the delay are kept across a session
change and an ECUReset (`lock()` keeps them): otherwise resetting the ECU would be a way
around the delay. Time is passed in.
"""

from __future__ import annotations

import hmac
import secrets
from collections.abc import Callable

from ecu_node.diag.nrc import Nrc, Refused
from hevhil.protocol.uds.security import KEY_LENGTH, SEED_LENGTH, key_for

MAX_ATTEMPTS = 3
LOCKOUT_S = 10.0


class SecurityAccess:
    """Level 1 security of the extended session; `unlocked` gates calibration writes."""

    def __init__(self, secret: bytes, max_attempts: int = MAX_ATTEMPTS,
                 lockout_s: float = LOCKOUT_S,
                 random_bytes: Callable[[int], bytes] = secrets.token_bytes) -> None:
        if not secret:
            raise ValueError("SecurityAccess: the secret is empty")
        self._secret = secret
        self.max_attempts, self.lockout_s = max_attempts, lockout_s
        self._random = random_bytes
        self.unlocked = False
        self.attempts = 0
        self._seed: bytes | None = None
        self._locked_until: float | None = None

    def request_seed(self, now: float) -> bytes:
        self._check_delay(now)
        if self.unlocked:
            return bytes(SEED_LENGTH)
        self._seed = self._random(SEED_LENGTH)
        return self._seed

    def send_key(self, key: bytes, now: float) -> None:
        """Unlock, or raise Refused with the NRC the standard gives."""
        self._check_delay(now)
        seed, self._seed = self._seed, None
        if seed is None:
            raise Refused(Nrc.REQUEST_SEQUENCE_ERROR, "no seed requested before this key")
        if len(key) == KEY_LENGTH and hmac.compare_digest(key, key_for(self._secret, seed)):
            self.unlocked, self.attempts = True, 0
            return
        self.attempts += 1
        if self.attempts >= self.max_attempts:
            self._locked_until = now + self.lockout_s
            raise Refused(Nrc.EXCEEDED_NUMBER_OF_ATTEMPTS,
                          f"{self.attempts} wrong keys: locked for {self.lockout_s:g} s")
        raise Refused(Nrc.INVALID_KEY, f"attempt {self.attempts} of {self.max_attempts}")

    def lock(self) -> None:
        """A session change, an S3 timeout or a reset: locked, any seed void."""
        self.unlocked, self._seed = False, None

    def _check_delay(self, now: float) -> None:
        if self._locked_until is None:
            return
        if now < self._locked_until:
            raise Refused(Nrc.REQUIRED_TIME_DELAY_NOT_EXPIRED,
                          f"{self._locked_until - now:.1f} s left")
        self._locked_until, self.attempts = None, 0
