"""SecurityAccess and guarded calibration writes, asked by udsoncan: the SecurityAccess seed/key
exchange, the lock-out after wrong keys, and a write that is queued, refused or applied at the next
step."""

from __future__ import annotations

import pytest
import udsoncan
from uds_bench import INITIAL, SECRET, Link, live_values, refused

from hevhil.protocol.uds.security import key_for

NRC = udsoncan.Response.Code


def _wrong_key(link: Link) -> int:
    seed = link.client.request_seed(1).service_data.seed
    wrong = bytes(b ^ 0xFF for b in key_for(SECRET, seed))
    return refused(link.client.send_key, 2, wrong)


def test_the_key_is_hmac_sha256_of_the_seed_and_unlocks(link: Link) -> None:
    client = link.client
    client.change_session(3)
    seed = client.request_seed(1).service_data.seed
    assert len(seed) == 4 and seed != bytes(4)
    assert client.send_key(2, key_for(SECRET, seed)).positive
    # unlocked: a seed request answers zeros (ISO 14229-1)
    assert client.request_seed(1).service_data.seed == bytes(4)


def test_three_wrong_keys_lock_out_until_the_delay_expires(link: Link) -> None:
    client, clock = link.client, link.bench.clock
    client.change_session(3)
    assert [_wrong_key(link) for _ in range(3)] == [
        NRC.InvalidKey, NRC.InvalidKey, NRC.ExceedNumberOfAttempts]
    assert refused(client.request_seed, 1) == NRC.RequiredTimeDelayNotExpired
    clock.advance(9.9)
    client.change_session(3)  # S3 has expired meanwhile
    assert refused(client.request_seed, 1) == NRC.RequiredTimeDelayNotExpired
    clock.advance(0.2)
    assert client.unlock_security_access(1).positive


def test_the_lock_out_survives_a_session_change_and_a_reset(fast_link: Link) -> None:
    client = fast_link.client
    client.change_session(3)
    for _ in range(3):
        _wrong_key(fast_link)
    client.ecu_reset(1)
    client.change_session(3)
    assert refused(client.request_seed, 1) == NRC.RequiredTimeDelayNotExpired


def test_a_key_needs_a_seed_before_it_and_each_seed_serves_one_key(fast_link: Link) -> None:
    client = fast_link.client
    client.change_session(3)
    assert refused(client.send_key, 2, bytes(4)) == NRC.RequestSequenceError
    seed = client.request_seed(1).service_data.seed
    assert refused(client.send_key, 2, bytes(4)) == NRC.InvalidKey
    assert refused(client.send_key, 2, key_for(SECRET, seed)) == NRC.RequestSequenceError


@pytest.mark.parametrize("request_hex, nrc", [
    ("27 03", NRC.SubFunctionNotSupported),  # a second level this ECU does not have
    ("27 01 00", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("27 02 00 00 00", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("27", NRC.IncorrectMessageLengthOrInvalidFormat),
])
def test_malformed_security_requests(fast_link: Link, request_hex: str, nrc: int) -> None:
    fast_link.client.change_session(3)
    request = bytes.fromhex(request_hex)
    assert fast_link.tester.raw_bytes(request) == bytes([0x7F, 0x27, nrc])


def _unlocked(link: Link) -> None:
    link.client.change_session(3)
    link.client.unlock_security_access(1)


def test_a_write_is_queued_then_applied_at_the_next_step_and_read_back(link: Link) -> None:
    client, bench = link.client, link.bench
    _unlocked(link)
    assert client.write_data_by_identifier(0xFD21, 120_500).positive  # smc.chi 120.5 Nm
    # the controllers still run on the old value until the loop's next step
    assert client.read_data_by_identifier(0xFD21).service_data.values[0xFD21] == (150_000,)
    assert bench.applied == []
    assert bench.calibration.apply_pending() == {"smc.chi": 120.5}
    assert bench.applied == [{"smc.chi": 120.5}]
    assert client.read_data_by_identifier(0xFD21).service_data.values[0xFD21] == (120_500,)
    assert bench.calibration.apply_pending() == {}  # applied once


def test_writes_need_the_extended_session_and_security_access(fast_link: Link) -> None:
    client = fast_link.client
    assert refused(client.write_data_by_identifier, 0xFD20, 1) == \
        NRC.ServiceNotSupportedInActiveSession
    client.change_session(3)
    assert refused(client.write_data_by_identifier, 0xFD20, 1) == NRC.SecurityAccessDenied
    assert fast_link.bench.calibration.apply_pending() == {}


@pytest.mark.parametrize("did, raw", [
    (0xFD22, 0),  # smc.sigma 0: below its 0.001 minimum
    (0xFD21, 2_000_001),  # smc.chi 2000.001 Nm: above 2000
    (0xFD23, 40_001),  # kp_min above the kp_max in effect (40)
    (0xFD26, 9_999),  # ki_max below the ki_min in effect (10)
])
def test_out_of_range_writes_arerefused(fast_link: Link, did: int, raw: int) -> None:
    _unlocked(fast_link)
    assert refused(fast_link.client.write_data_by_identifier, did, raw) == \
        NRC.RequestOutOfRange
    assert fast_link.bench.calibration.apply_pending() == {}


def test_a_range_moves_when_written_in_order(fast_link: Link) -> None:
    _unlocked(fast_link)
    fast_link.client.write_data_by_identifier(0xFD24, 80_000)  # kp_max 80 first
    fast_link.client.write_data_by_identifier(0xFD23, 60_000)  # then kp_min 60 fits
    assert fast_link.bench.calibration.apply_pending() == {"fuzzy_pi.kp_max": 80.0,
                                                           "fuzzy_pi.kp_min": 60.0}


def test_writes_are_refused_while_the_clutch_slips(fast_link: Link) -> None:
    _unlocked(fast_link)
    fast_link.bench.live.publish(live_values(clutch_slipping=True))
    assert refused(fast_link.client.write_data_by_identifier, 0xFD20, 3000) == \
        NRC.ConditionsNotCorrect
    fast_link.bench.live.publish(live_values(clutch_slipping=False))
    assert fast_link.client.write_data_by_identifier(0xFD20, 3000).positive


@pytest.mark.parametrize("request_hex, nrc", [
    ("2E F1 95 41", NRC.RequestOutOfRange),  # the software version is not writable
    ("2E 12 34 00", NRC.RequestOutOfRange),  # no such DID
    ("2E FD 20 00 01", NRC.IncorrectMessageLengthOrInvalidFormat),  # 2 bytes, not 4
    ("2E FD 20", NRC.IncorrectMessageLengthOrInvalidFormat),
])
def test_malformed_writes(fast_link: Link, request_hex: str, nrc: int) -> None:
    _unlocked(fast_link)
    request = bytes.fromhex(request_hex)
    assert fast_link.tester.raw_bytes(request) == bytes([0x7F, 0x2E, nrc])


def test_a_reset_drops_queued_writes_and_restores_the_configured_values(
        fast_link: Link) -> None:
    client, bench = fast_link.client, fast_link.bench
    _unlocked(fast_link)
    client.write_data_by_identifier(0xFD20, 5000)
    bench.calibration.apply_pending()
    client.write_data_by_identifier(0xFD22, 900)
    client.ecu_reset(1)
    assert bench.calibration.apply_pending() == {}
    values = client.read_data_by_identifier([0xFD20, 0xFD22]).service_data.values
    assert (values[0xFD20], values[0xFD22]) == ((round(INITIAL["smc.k"] * 1000),),
                                                (round(INITIAL["smc.sigma"] * 1000),))
