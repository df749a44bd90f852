"""The generated encode and check functions do what the codec's loops over signals did.

Each is held to a reference written as those loops were (`_loop_encode`, `_loop_check`):
- encode, on random mixes of values in range, beyond it, NaN, infinite and missing, with
  and without a Step: the same bytes, or the same EncodeError with the same text (the first
  problem in DBC order), and the same saturation counts either way;
- check, on random payloads (many with several problems) and on every count of each field in
  an otherwise valid payload: the same first problem, or the same values down to each
  value's type and last bit. Raw counts come from cantools, for the project's DBC and for a
  DBC of signed, big-endian and negative-scale signals, where a range check no count can fail
  is left out of the generated source.
(tests/protocol/test_codec_on_packer.py holds the bytes and values to cantools; the codec's
own errors, E2E and counters are in tests/bus/test_codec.py.)
"""

from __future__ import annotations

import math
import random
from collections import Counter
from collections.abc import Mapping

import cantools
import pytest
from cantools.database.can import Message

from hevhil.protocol.checked import check_function, check_source, main
from hevhil.protocol.codec import EncodeError, Encoder, profile2_crc
from hevhil.protocol.dbc import COUNTER, PROTOCOL_SIGNALS, STEP, load_dbc
from hevhil.protocol.layout import MessageLayout, message_layout
from hevhil.protocol.packing import packer, packing_plan

DBC = load_dbc()
MESSAGES = [m.name for m in DBC.db.messages]
FRAMES = 3000

# Signed, big-endian, negative-scale and whole-number-scaled signals and a value table that
# leaves a count of the range out; BigTail's range is its whole field (no range check).
OTHER_DBC = """VERSION ""
BU_: A B
BO_ 256 Mixed: 8 A
 SG_ AliveCounter : 0|4@1+ (1,0) [0|15] "" B
 SG_ BigS : 11|9@0- (0.25,0) [-60|60] "" B
 SG_ LittleS : 26|13@1- (-0.1,5) [-400|400] "" B
 SG_ Mode : 39|3@1+ (1,0) [0|5] "" B
 SG_ Whole : 42|6@1- (2,-3) [-60|50] "" B
 SG_ BigTail : 53|11@0+ (0.5,-2) [-2|1021.5] "" B
VAL_ 256 Mode 0 "A" 1 "B" 2 "C" 3 "D" 4 "E" ;
"""
OTHER = cantools.database.load_string(OTHER_DBC, database_format="dbc")
ALL = [(DBC.message(name), DBC.layout(name)) for name in MESSAGES] + \
      [(m, message_layout(m)) for m in OTHER.messages]
IDS = [m.name for m, _ in ALL]


# -- the references: the codec's loops as they were ----------------------------------------

def _loop_encode(name: str, signals: Mapping[str, float], counter: int, step: int | None,
                 saturated: Counter[str]) -> bytes:
    layout = DBC.layout(name)
    row: list[float] = [0] * len(layout.signals)
    for at, signal in enumerate(layout.signals):
        if signal.name in PROTOCOL_SIGNALS:
            continue
        if signal.name not in signals:
            raise EncodeError(f'message "{name}" needs signal "{signal.name}", '
                              f"got only {sorted(signals)}")
        value = float(signals[signal.name])
        if not math.isfinite(value):
            raise EncodeError(f'Expected signal "{signal.name}" in message "{name}" to be '
                              f"finite, but got {value}.")
        if not signal.minimum <= value <= signal.maximum:
            saturated[signal.name] += 1
            value = min(max(value, signal.minimum), signal.maximum)
        row[at] = value
    names = [s.name for s in layout.signals]
    row[names.index(COUNTER)] = counter
    if STEP in names:
        if step is None:
            raise EncodeError(f'message "{name}" needs a Step, got None')
        row[names.index(STEP)] = step % DBC.step_modulo
    data = bytearray(packer(layout).pack(*row))
    data[0] = profile2_crc(data, DBC.data_id[name])
    return bytes(data)


def _problems(message: Message, layout: MessageLayout, data: bytes) -> list[str]:
    """Every problem of a payload in DBC order, as the decoder's loop met them (it stopped at
    the first), with cantools' raw counts and scaling."""
    raw = message.decode(data, decode_choices=False, scaling=False)
    problems = []
    for signal, laid in zip(message.signals, layout.signals, strict=True):
        value, half = raw[signal.name], abs(laid.scale) / 2
        if signal.name not in PROTOCOL_SIGNALS and laid.choices is not None \
                and value not in laid.choices:
            problems.append("value_table")
        physical = value * signal.scale + signal.offset
        physical = int(physical) if isinstance(physical, int) else float(physical)
        if not laid.minimum - half <= physical <= laid.maximum + half:
            problems.append("range")
    return problems


def _loop_check(message: Message, layout: MessageLayout, data: bytes) -> object:
    problems = _problems(message, layout, data)
    if problems:
        return problems[0]
    raw = message.decode(data, decode_choices=False, scaling=False)
    values = message.decode(data, decode_choices=False)
    return _exact(values), raw[COUNTER]


def _exact(values: Mapping[str, object]) -> dict[str, tuple[type, str]]:
    return {name: (type(value), repr(value)) for name, value in values.items()}


def _ours(message: Message, layout: MessageLayout, data: bytes) -> object:
    checked = check_function(packing_plan(layout))(data)
    return checked if isinstance(checked, str) else (_exact(checked[0]), checked[1])


# -- encode --------------------------------------------------------------------------------

def _random_value(rng: random.Random, low: float, high: float) -> float | int | None:
    """Mostly in range; sometimes beyond it, NaN, infinite, an int, or missing (None)."""
    kind = rng.choices(["in", "beyond", "nan", "inf", "int", "missing"],
                       weights=[70, 14, 3, 3, 6, 4])[0]
    span = high - low
    return {"in": lambda: rng.uniform(low, high),
            "beyond": lambda: rng.choice((low - rng.uniform(0, span), high + rng.uniform(0, span))),
            "nan": lambda: math.nan,
            "inf": lambda: rng.choice((math.inf, -math.inf)),
            "int": lambda: rng.randint(math.floor(low) - 2, math.ceil(high) + 2),
            "missing": lambda: None}[kind]()


def _outcome(encode, *args: object) -> bytes | tuple[type, str]:  # noqa: ANN001
    try:
        return encode(*args)
    except EncodeError as exc:
        return type(exc), str(exc)


@pytest.mark.parametrize("name", MESSAGES)
def test_encode_reports_what_the_loop_did_and_counts_the_same(name: str) -> None:
    app = [s for s in DBC.layout(name).signals if s.name not in PROTOCOL_SIGNALS]
    rng = random.Random(f"checked-encode-{name}")
    encoder, saturated, errors = Encoder(DBC, name), Counter[str](), Counter[str]()
    for _ in range(FRAMES):
        drawn = {s.name: _random_value(rng, s.minimum, s.maximum) for s in app}
        signals = {n: v for n, v in drawn.items() if v is not None}
        step = None if rng.random() < 0.05 else rng.randint(-300, 3000)
        counter = encoder.counter
        expected = _outcome(_loop_encode, name, signals, counter, step, saturated)
        frame = _outcome(encoder.encode, signals, step)
        ours = frame if isinstance(frame, tuple) else bytes(frame.data)
        assert ours == expected, signals
        assert encoder.saturated == saturated
        assert encoder.counter == (counter if isinstance(ours, tuple)
                                   else (counter + 1) % DBC.counter_modulo)
        errors.update([ours[1].split('"')[0] if isinstance(ours, tuple) else "bytes"])
    assert len(errors) >= 3, errors  # frames, and both kinds of signal error at least


def test_encode_stops_at_the_first_problem_in_dbc_order() -> None:
    encoder = Encoder(DBC, "ECU_Command")  # EngineTorqueReq, MotorTorqueReq, ... DriveMode
    command = {"EngineTorqueReq": 900.0, "MotorTorqueReq": math.nan, "ClutchForceReq": 0.0}
    with pytest.raises(EncodeError, match='"MotorTorqueReq" in message "ECU_Command" to be '
                                          "finite, but got nan"):
        encoder.encode(command)  # not the missing StarterReq after it, nor the Step
    assert encoder.saturated == {"EngineTorqueReq": 1}  # the one before it was counted
    with pytest.raises(EncodeError, match='needs signal "StarterReq"'):
        encoder.encode({**command, "MotorTorqueReq": -900.0, "DriveMode": math.inf})
    assert encoder.saturated == {"EngineTorqueReq": 2, "MotorTorqueReq": 1}
    assert encoder.counter == 0


# -- check ---------------------------------------------------------------------------------

@pytest.mark.parametrize(("message", "layout"), ALL, ids=IDS)
def test_check_gives_the_loops_first_problem_or_values(message: Message, layout) -> None:  # noqa: ANN001
    rng = random.Random(f"checked-check-{message.name}")
    for _ in range(FRAMES):
        data = rng.randbytes(message.length)
        assert _ours(message, layout, data) == _loop_check(message, layout, data), data.hex()


@pytest.mark.parametrize(("message", "layout"), ALL, ids=IDS)
def test_check_on_every_count_of_each_field(message: Message, layout) -> None:  # noqa: ANN001
    """Every count of each field up to 14 bits, the others valid: each field's own checks,
    the left-out range checks among them, against the loop's."""
    base = {s.name: (min(s.choices) if s.choices else round((s.raw_low + s.raw_high) / 2))
            for s in layout.signals}
    for signal in layout.signals:
        if signal.length > 14:
            continue
        counts = range(-(1 << (signal.length - 1)), 1 << (signal.length - 1)) if signal.signed \
            else range(1 << signal.length)
        for count in counts:
            data = message.encode({**base, signal.name: count}, scaling=False, strict=False)
            assert _ours(message, layout, data) == _loop_check(message, layout, data), \
                (signal.name, count)


def test_the_generated_source_leaves_out_only_range_checks_no_count_fails() -> None:
    layout = message_layout(OTHER.messages[0])
    source = check_source(packing_plan(layout))
    assert "# BigTail: every count in range" in source  # 0..2047 * 0.5 - 2 is the range
    assert "# Whole\n" in source and "# BigS\n" in source and "# LittleS\n" in source
    assert "not in {0, 1, 2, 3, 4}" in source  # Mode 5 is in range, not in the table


def test_every_message_has_its_generated_encode_and_check_to_read(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 0
    dump = capsys.readouterr().out
    for name in MESSAGES:
        assert f"# {name} (frame" in dump
        assert f'"""{name}: application values checked and saturated' in dump
        assert f'"""{name}: {DBC.message(name).length} payload bytes -> (physical values' in dump
