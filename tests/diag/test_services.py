"""Sessions, TesterPresent, ReadDataByIdentifier and ECUReset, asked by udsoncan over ISO-TP;
the negative answers to unknown services, wrong lengths and sub-functions; functional requests."""

from __future__ import annotations

import importlib.metadata

import pytest
import udsoncan
from uds_bench import SERIAL, Bench, Link, UdsTester, bus_pair, live_values, refused

NRC = udsoncan.Response.Code


def test_sessions_switch_and_answer_their_timing(link: Link) -> None:
    client = link.client
    answer = client.change_session(3).service_data
    assert (answer.p2_server_max, answer.p2_star_server_max) == (0.050, 5.0)
    assert client.read_data_by_identifier(0xF186).service_data.values[0xF186] == (3,)
    client.change_session(1)
    assert client.read_data_by_identifier(0xF186).service_data.values[0xF186] == (1,)


def test_unsupported_session_isrefused(link: Link) -> None:
    assert refused(link.client.change_session, 2) == NRC.SubFunctionNotSupported


def test_one_read_returns_identity_and_live_values(link: Link) -> None:
    bench = link.bench
    bench.live.publish(live_values())
    values = link.client.read_data_by_identifier(
        [0xF195, 0xF18C, 0xFD00, 0xFD01, 0xFD02, 0xFD03, 0xFD04, 0xFD05, 0xFD06, 0xFD07,
         0xFD10, 0xFD11, 0xFD20]).service_data.values
    assert values[0xF195].rstrip() == importlib.metadata.version("hevhil")
    assert values[0xF18C].rstrip() == SERIAL
    assert values[0xFD00] == (bench.dbc.hash32,)
    # raw values as the README's table codes them: case III is 2, CLUTCH_SLIP 3 in the DBC
    assert [values[n][0] for n in range(0xFD01, 0xFD08)] == [2, 3, -1250, 12500, 60000, 420, 2]
    assert (values[0xFD10], values[0xFD11], values[0xFD20]) == ((13500,), (2025,), (2000,))


def test_unknown_dids_are_left_out_and_none_known_is_out_of_range(link: Link) -> None:
    answer = link.tester.raw(bytes.fromhex("22 F186 1234"))
    assert answer.positive and answer.data == bytes.fromhex("F186 01")
    assert link.tester.raw(bytes.fromhex("22 1234")).code == NRC.RequestOutOfRange
    # the message-ID DID only exists inside DTC snapshots
    assert link.tester.raw(bytes.fromhex("22 FD12")).code == NRC.RequestOutOfRange


def test_live_values_before_the_first_control_step_are_not_ready(link: Link) -> None:
    assert link.tester.raw(bytes.fromhex("22 FD02")).code == NRC.ConditionsNotCorrect
    # identity needs no control step
    assert link.tester.raw(bytes.fromhex("22 F186")).positive


@pytest.mark.parametrize("request_hex, nrc", [
    ("31 01 02 03", NRC.ServiceNotSupported),  # RoutineControl: this ECU has none
    ("85 01", NRC.ServiceNotSupported),
    ("22 F1", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("22", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("10", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("10 03 00", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("3E", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("3E 00 00", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("3E 01", NRC.SubFunctionNotSupported),
    ("11 02", NRC.SubFunctionNotSupported),  # keyOffOnReset
    ("11 01 00", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("14 FF FF", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("19", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("19 02", NRC.IncorrectMessageLengthOrInvalidFormat),
    ("19 0A", NRC.SubFunctionNotSupported),
    ("2E FD 20 00 00 00 01", NRC.ServiceNotSupportedInActiveSession),
    ("27 01", NRC.ServiceNotSupportedInActiveSession),
])
def test_malformed_and_unsupported_requests_get_the_standard_code(
        shared_link: Link, request_hex: str, nrc: int) -> None:
    request = bytes.fromhex(request_hex)
    assert shared_link.tester.raw_bytes(request) == bytes([0x7F, request[0], nrc])


def test_tester_present_answers_or_stays_silent_when_asked(link: Link) -> None:
    client = link.client
    assert client.tester_present().positive
    with client.suppress_positive_response:
        assert client.tester_present() is None
    # no stray answer is waiting: the next request gets its own
    assert client.read_data_by_identifier(0xF186).service_data.values[0xF186] == (1,)
    # a negative answer is never suppressed
    assert link.tester.raw(bytes.fromhex("3E 81")).code == NRC.SubFunctionNotSupported


def test_s3_timeout_returns_to_default_and_tester_present_holds_the_session(link: Link) -> None:
    client, clock = link.client, link.bench.clock
    client.change_session(3)
    for _ in range(3):  # 4.9 s apart, 14.7 s in all: each request restarts S3
        clock.advance(4.9)
        client.tester_present()
    assert client.read_data_by_identifier(0xF186).service_data.values[0xF186] == (3,)
    clock.advance(5.1)
    assert client.read_data_by_identifier(0xF186).service_data.values[0xF186] == (1,)


def test_s3_timeout_relocks_security(fast_link: Link) -> None:
    client, clock = fast_link.client, fast_link.bench.clock
    client.change_session(3)
    client.unlock_security_access(1)
    clock.advance(5.1)
    assert fast_link.tester.raw(bytes.fromhex("2E FD20 00000001")).code == \
        NRC.ServiceNotSupportedInActiveSession
    client.change_session(3)
    assert refused(client.write_data_by_identifier, 0xFD20, 1) == NRC.SecurityAccessDenied


def test_ecu_reset_answers_then_signals_the_node(link: Link) -> None:
    client, bench = link.client, link.bench
    client.change_session(3)
    assert client.ecu_reset(1).positive
    assert bench.wait_resets(1) == [1]  # the node is told once the answer has left
    assert client.read_data_by_identifier(0xF186).service_data.values[0xF186] == (1,)
    client.ecu_reset(3)
    assert bench.wait_resets(2) == [1, 3]


def test_ecu_reset_is_refused_while_the_clutch_slips(fast_link: Link) -> None:
    fast_link.bench.live.publish(live_values(clutch_slipping=True))
    assert refused(fast_link.client.ecu_reset, 1) == NRC.ConditionsNotCorrect
    assert fast_link.bench.resets == []


def test_functional_requests_are_answered_and_unsupported_ones_stay_silent(
        bench: Bench) -> None:
    server_bus, tester_bus = bus_pair("virtual")
    from ecu_node.diag.transport import serve

    endpoint = serve(server_bus, bench.server, clock=bench.clock)
    functional = UdsTester(tester_bus, txid=0x7DF)
    try:
        functional.client.conn.send(bytes.fromhex("85 01"))  # silent: serviceNotSupported
        functional.client.conn.send(bytes.fromhex("22 1234"))  # silent: requestOutOfRange
        functional.client.conn.send(bytes.fromhex("22 F1"))  # answered: incorrect length
        assert functional.client.conn.wait_frame(timeout=5.0, exception=True) == \
            bytes.fromhex("7F 22 13")
        # requests on one address are answered in order: nothing came for the first two
        assert functional.client.tester_present().positive
        assert endpoint.endpoint.requests["functional"] == 4
    finally:
        functional.close()
        endpoint.stop()
        server_bus.shutdown()
        tester_bus.shutdown()


def test_an_answer_longer_than_iso_tp_carries_is_refused(fast_link: Link) -> None:
    # a 401-byte request (multi-frame, with the server's flow control) for 200 x 22 bytes
    request = bytes([0x22]) + bytes.fromhex("F195") * 200
    assert fast_link.tester.raw_bytes(request) == bytes([0x7F, 0x22, NRC.ResponseTooLong])
