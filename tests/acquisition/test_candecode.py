"""CAN decoding with a signal database: values, J1939 matching, unknown ids, length mismatch;
a file that is no database refused without quoting it."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.blocks import make_frames
from torsionlab.acquisition.candecode import CanDecoder
from torsionlab.errors import ConfigError

from support.paths import DBC as BENCH_DBC

DBC = """VERSION ""
BO_ 256 BENCH_SPEED: 8 Bench
 SG_ InputSpeed : 0|16@1+ (0.25,0) [0|16383.75] "rpm" Logger
 SG_ InputTorque : 16|16@1- (0.1,0) [-3276.8|3276.7] "N m" Logger
"""


J1939 = """VERSION ""
BU_: Engine
BO_ 2364540158 EEC1: 8 Engine
 SG_ EngineSpeed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" Vector__XXX
BA_DEF_  "ProtocolType" STRING ;
BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","J1939PG";
BA_ "ProtocolType" "J1939";
BA_ "VFrameFormat" BO_ 2364540158 3;
"""


def speed_payload(rpm: float, torque: float) -> bytes:
    return (
        round(rpm / 0.25).to_bytes(2, "little")
        + round(torque / 0.1).to_bytes(2, "little", signed=True)
        + bytes(4)
    )


def test_values_and_units():
    decoder = CanDecoder(DBC, "bench.dbc")
    assert [(s.name, s.unit) for s in decoder.signals] == [
        ("BENCH_SPEED.InputSpeed", "rpm"),
        ("BENCH_SPEED.InputTorque", "N m"),
    ]
    frames = make_frames(
        [0.5, 0.6], [256, 256], [speed_payload(1234.5, -12.3), speed_payload(3500, 250.0)]
    )
    result = decoder.decode(frames)
    t, rpm = result.series["BENCH_SPEED.InputSpeed"]
    np.testing.assert_array_equal(t, [0.5, 0.6])
    np.testing.assert_allclose(rpm, [1234.5, 3500.0])
    np.testing.assert_allclose(result.series["BENCH_SPEED.InputTorque"][1], [-12.3, 250.0])
    assert (result.unknown, result.errors) == (0, 0)


def test_unknown_ids_error_and_remote_frames_are_not_decoded():
    decoder = CanDecoder(DBC, "bench.dbc")
    frames = make_frames(
        [0.0, 0.1, 0.2, 0.3],
        [256, 0x7FF, 256, 256],
        [speed_payload(1000, 0)] * 4,
        is_error=[False, False, True, False],
        is_remote=[False, False, False, True],
    )
    result = decoder.decode(frames)
    assert result.unknown == 1 and result.series["BENCH_SPEED.InputSpeed"][1].size == 1
    extended = make_frames([0.0], [256], [speed_payload(1000, 0)], is_extended=True)
    assert decoder.decode(extended).unknown == 1  # an extended 0x100 is another frame


def test_j1939_matches_any_source_address_and_priority():
    decoder = CanDecoder(J1939, "j1939.dbc")
    payload = bytes(3) + int(650 / 0.125).to_bytes(2, "little") + bytes(3)
    frames = make_frames([0.0, 0.1], [0x0CF00400, 0x18F00417], [payload, payload], is_extended=True)
    np.testing.assert_allclose(decoder.decode(frames).series["EEC1.EngineSpeed"][1], [650.0, 650.0])


def test_a_few_short_frames_are_counted_a_wrong_database_is_an_error():
    decoder = CanDecoder(DBC, "bench.dbc")
    good = make_frames(np.arange(20) * 0.01, [256] * 20, [speed_payload(1000, 0)] * 20)
    short = make_frames([0.3], [256], [b"\x01"])
    assert decoder.decode(np.concatenate([good, short])).errors == 1
    decoder.check()
    wrong = CanDecoder(DBC, "bench.dbc")
    wrong.decode(make_frames(np.arange(12) * 0.01, [256] * 12, [b"\x01\x02"] * 12))
    with pytest.raises(
        ConfigError, match=r"BENCH_SPEED \(id 0x100\) expects 8 bytes.*lengths 2"
    ) as info:
        wrong.check()
    assert info.value.where == "bench.dbc"


SHADOW = "root:$6$secret-hash:19000:0:99999:7:::\ndaemon:*:19000:0:99999:7:::\n"


@pytest.mark.parametrize(
    ("text", "name", "message"),
    [
        (SHADOW, "/etc/shadow", "not a DBC database: syntax error at line 1, column 6"),
        (SHADOW, "shadow.dbc", "not a DBC database: syntax error at line 1, column 6"),
        ("BO_ this is not a dbc", "broken.dbc", "not a DBC database: syntax error at line 1"),
        (SHADOW, "bus.kcd", "not a KCD database: syntax error at line 1, column 5"),
        (SHADOW, "bus.arxml", "not an ARXML database: syntax error at line 1, column 5"),
        ("<x>", "bus.xml", "not an ARXML database: syntax error at line 1, column 3"),
        (SHADOW, "bus.sym", "not a SYM database: "),
        (
            'VERSION ""\nBO_ 256 X: 8 Y\n SG_ a : 0|99@1+ (1,0) [0|1] "" Z\n',
            "bus.dbc",
            "not a DBC database: The signal a does not fit in message X.",
        ),
    ],
)
def test_a_database_that_does_not_parse_is_named_without_its_content(text, name, message):
    with pytest.raises(ConfigError) as info:
        CanDecoder(text, name)
    assert info.value.where == name and info.value.message.startswith(message)
    for line in SHADOW.splitlines():
        for secret in ("secret-hash", "daemon", line[:12]):
            assert secret not in str(info.value)


def test_vectorized_decoding_equals_cantools_frame_by_frame():
    """Every signal layout (both byte orders, signed, odd lengths and starts) against cantools."""
    import cantools
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from torsionlab.acquisition.candecode import decode_columns

    @settings(max_examples=60, deadline=None)
    @given(
        start=st.integers(0, 63),
        length=st.integers(1, 32),
        big_endian=st.booleans(),
        signed=st.booleans(),
        payloads=st.lists(st.binary(min_size=8, max_size=8), min_size=1, max_size=20),
    )
    def check(start, length, big_endian, signed, payloads):
        if big_endian:
            msb = 8 * (start // 8) + (7 - start % 8)
            if msb + length > 64:
                return
            order = 0
        else:
            if start + length > 64:
                return
            order = 1
        sign = "-" if signed else "+"
        dbc = f'VERSION ""\nBO_ 1 M: 8 X\n SG_ S : {start}|{length}@{order}{sign} (0.5,-3) [0|0] "" X\n'
        message = cantools.database.load_string(dbc).get_message_by_name("M")
        data = np.frombuffer(b"".join(payloads), np.uint8).reshape(-1, 8)
        got = decode_columns(message, data)["S"]
        want = [message.decode(p, decode_choices=False)["S"] for p in payloads]
        np.testing.assert_allclose(got, want)

    check()


def test_blocks_without_data_frames_decode_to_nothing():
    decoder = CanDecoder(BENCH_DBC.read_text(), "v.dbc")
    remote = make_frames([0.0], [0x100], [b""], is_remote=True)
    assert decoder.decode(remote).series == {}
    assert decoder.decode(remote[:0]).series == {}
