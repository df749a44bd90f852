"""Encoder and Decoder against the project DBC: saturation, E2E, counters, bad frames."""

from __future__ import annotations

import math

import can
import pytest
from cantools.autosar import apply_profile2_crc, check_profile2_crc

from hevhil.protocol.codec import Decoder, EncodeError, Encoder, roundtrip
from hevhil.protocol.dbc import load_dbc

T = 2_000_000
SPEEDS = {"EngineSpeed": 800.0, "MotorSpeed": 1170.0, "VehicleSpeed": 20.0, "ClutchState": 1}
COMMAND = {"EngineTorqueReq": 50.0, "MotorTorqueReq": 100.0, "ClutchForceReq": 3000.0,
           "StarterReq": 1, "IgnitionReq": 1, "DriveMode": 3}


@pytest.fixture(scope="module")
def dbc():
    return load_dbc()


@pytest.fixture()
def link(dbc):
    """The plant's PLANT_Speeds encoder and the ECU's decoder, one good frame already through."""
    encoder, decoder = Encoder(dbc, "PLANT_Speeds"), Decoder(dbc, "ECU")
    assert roundtrip(encoder, decoder, SPEEDS, 0, step=0) is not None
    return encoder, decoder


def reframe(msg: can.Message, data: bytes | bytearray, **changes) -> can.Message:
    fields = dict(arbitration_id=msg.arbitration_id, data=bytes(data), is_extended_id=False)
    fields.update(changes)
    return can.Message(**fields)


def test_frame_carries_counter_step_and_a_correct_profile2_crc(dbc) -> None:
    encoder = Encoder(dbc, "PLANT_Speeds")
    frames = [encoder.encode(SPEEDS, step=300 + k) for k in range(17)]
    msg = frames[0]
    assert msg.arbitration_id == 0xB1 and not msg.is_extended_id and msg.dlc == 8
    assert check_profile2_crc(bytes(msg.data), dbc.data_id["PLANT_Speeds"])
    decoded = encoder.message.decode(bytes(msg.data), decode_choices=False)
    assert decoded["Step"] == 300 % 256
    assert [f.data[1] & 0x0F for f in frames] == [k % 16 for k in range(17)]


def test_roundtrip_quantises_to_the_dbc_resolution(dbc, link) -> None:
    encoder, decoder = link
    values = roundtrip(encoder, decoder, {**SPEEDS, "MotorSpeed": 1170.13}, T, step=1)
    assert values["MotorSpeed"] == 1170.25 and values["Step"] == 1
    assert decoder.last["PLANT_Speeds"] is values


def test_out_of_range_values_are_saturated_and_counted(dbc) -> None:
    encoder, decoder = Encoder(dbc, "ECU_Command"), Decoder(dbc, "PLANT")
    values = roundtrip(encoder, decoder, {**COMMAND, "MotorTorqueReq": 2000.0}, 0, step=0)
    assert values["MotorTorqueReq"] == 850.0
    assert encoder.saturated == {"MotorTorqueReq": 1}


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_are_never_encoded(dbc, bad: float) -> None:
    encoder = Encoder(dbc, "ECU_Command")
    with pytest.raises(EncodeError, match='"MotorTorqueReq" in message "ECU_Command"'):
        encoder.encode({**COMMAND, "MotorTorqueReq": bad}, step=0)
    assert encoder.counter == 0  # nothing was sent, so the counter did not advance


def test_missing_signal_or_step_is_an_encode_error(dbc) -> None:
    encoder = Encoder(dbc, "ECU_Command")
    with pytest.raises(EncodeError, match='needs signal "DriveMode"'):
        encoder.encode({k: v for k, v in COMMAND.items() if k != "DriveMode"}, step=0)
    with pytest.raises(EncodeError, match="needs a Step"):
        encoder.encode(COMMAND)


def test_flipped_bit_fails_the_crc_and_the_last_value_is_held(link) -> None:
    encoder, decoder = link
    held = decoder.last["PLANT_Speeds"]
    msg = encoder.encode({**SPEEDS, "VehicleSpeed": 25.0}, step=1)
    data = bytearray(msg.data)
    data[6] ^= 0x04
    assert decoder.decode(reframe(msg, data), T) is None
    assert decoder.last["PLANT_Speeds"] is held and held["VehicleSpeed"] == 20.0
    assert decoder.states["PLANT_Speeds"].counts["crc"] == 1


def test_wrong_data_id_fails_the_crc(dbc, link) -> None:
    encoder, decoder = link
    msg = encoder.encode(SPEEDS, step=1)
    forged = apply_profile2_crc(bytes(msg.data), dbc.data_id["PLANT_Speeds"] + 1)
    assert decoder.decode(reframe(msg, forged), T) is None
    assert decoder.states["PLANT_Speeds"].counts["crc"] == 1


@pytest.mark.parametrize("length", [7, 12])
def test_wrong_dlc_is_rejected_and_counted(link, length: int) -> None:
    encoder, decoder = link
    msg = encoder.encode(SPEEDS, step=1)
    data = (bytes(msg.data) + bytes(8))[:length]
    wrong = reframe(msg, data, is_fd=length > 8)
    assert decoder.decode(wrong, T) is None
    assert decoder.states["PLANT_Speeds"].counts["dlc"] == 1


@pytest.mark.parametrize("kind, changes", [
    ("unknown_id", {"arbitration_id": 0x123}),
    ("extended_id", {"is_extended_id": True}),
    ("remote_frame", {"is_remote_frame": True}),
    ("error_frame", {"is_error_frame": True}),
    ("own_frame", {"arbitration_id": 0xA0}),  # ECU_Command: the ECU's own frame echoed back
])
def test_frames_that_are_not_ours_are_ignored_without_effect(link, kind, changes) -> None:
    encoder, decoder = link
    before = dict(decoder.states["PLANT_Speeds"].counts)
    msg = encoder.encode({**SPEEDS, "VehicleSpeed": 30.0}, step=1)
    data = b"" if kind == "remote_frame" else msg.data  # an RTR frame carries no data
    assert decoder.decode(reframe(msg, data, **changes), T) is None
    assert decoder.ignored == {kind: 1}
    assert dict(decoder.states["PLANT_Speeds"].counts) == before
    assert decoder.last["PLANT_Speeds"]["VehicleSpeed"] == 20.0


def _raw_frame(dbc, name: str, raw: dict, counter: int = 1) -> can.Message:
    """A frame with exactly these raw values and a valid CRC: what a buggy sender would send."""
    message = dbc.message(name)
    values = {s.name: 0 for s in message.signals} | raw | {"AliveCounter": counter}
    payload = message.encode(values, scaling=False, strict=False)
    data = apply_profile2_crc(payload, dbc.data_id[name])
    return can.Message(arbitration_id=message.frame_id, data=data, is_extended_id=False)


def test_out_of_range_raw_value_is_rejected(dbc, link) -> None:
    _, decoder = link
    # VehicleSpeed raw 2047 is 102.35 km/h, beyond the DBC's 0..100.
    frame = _raw_frame(dbc, "PLANT_Speeds", {"VehicleSpeed": 2047, "ClutchState": 1})
    assert decoder.decode(frame, T) is None
    assert decoder.states["PLANT_Speeds"].counts["range"] == 1


def test_unknown_value_table_entry_is_rejected(dbc, link) -> None:
    _, decoder = link
    frame = _raw_frame(dbc, "PLANT_Speeds", {"ClutchState": 3})
    assert decoder.decode(frame, T) is None
    assert decoder.states["PLANT_Speeds"].counts["value_table"] == 1


def test_reserved_mode_outside_the_range_is_never_actuated(dbc) -> None:
    decoder = Decoder(dbc, "PLANT")
    frame = _raw_frame(dbc, "ECU_Command", {"DriveMode": 7}, counter=0)
    assert decoder.decode(frame, 0) is None
    assert "ECU_Command" not in decoder.last
    assert decoder.states["ECU_Command"].counts["range"] == 1


def test_replayed_frame_is_not_used(link) -> None:
    encoder, decoder = link
    msg = encoder.encode({**SPEEDS, "VehicleSpeed": 21.0}, step=1)
    assert decoder.decode(msg, T) is not None
    assert decoder.decode(msg, 2 * T) is None
    assert decoder.states["PLANT_Speeds"].counts["repeated"] == 1


def test_receive_ids_are_what_the_node_receives(dbc) -> None:
    assert Decoder(dbc, "PLANT").receive_ids == [0xA0, 0x301, 0x701]
    assert Decoder(dbc, "ECU").receive_ids == [0xB0, 0xB1, 0x300, 0x700]
