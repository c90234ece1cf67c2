"""Navdata codec: layout, checksum, option walking, and fuzzing of the decoder."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.ardrone import (
    NAVDATA_CKS_TAG,
    NAVDATA_DEMO_SIZE,
    NAVDATA_HEADER,
    NAVDATA_START,
    CtrlState,
    DroneState,
    Navdata,
    NavdataDemo,
    NavdataTag,
    decode_navdata,
    encode_navdata,
    make_ctrl_state,
    navdata_checksum,
    split_ctrl_state,
)
from shared.errors import CodecError

FUZZ = settings(deadline=None, max_examples=300)


def _hand_packet(options: bytes, state: int = 0, seq: int = 7, vision: int = 0) -> bytes:
    """A packet built independently of the encoder: header, options, checksum."""
    body = struct.pack("<IIII", 0x55667788, state, seq, vision) + options
    cks = sum(body) % 2**32
    return body + struct.pack("<HHI", 0xFFFF, 8, cks)


def _demo_payload() -> bytes:
    ctrl = (3 << 16) | 1  # CTRL_FLYING, minor 1
    head = struct.pack("<IIfffifffI", ctrl, 87, 1500.0, -2500.0, 90000.0, 1234, 10, -20, 30, 5)
    rest = struct.pack("<9f3fII9f3f", *range(9), 1, 2, 3, 42, 131072, *range(9, 18), 4, 5, 6)
    return head + rest


DEMO_OPTION = struct.pack("<HH", 0, 148) + _demo_payload()


def test_constants() -> None:
    assert NAVDATA_START == b"\x01\x00\x00\x00"
    assert NAVDATA_HEADER == 0x55667788
    assert NAVDATA_DEMO_SIZE == 148
    assert len(DEMO_OPTION) == 148


def test_drone_state_bits() -> None:
    assert len(list(DroneState)) == 32
    assert {m.value for m in DroneState} == {1 << i for i in range(32)}
    assert DroneState.FLY == 1
    assert DroneState.COMMAND == 1 << 6
    assert DroneState.NAVDATA_DEMO == 1 << 10
    assert DroneState.NAVDATA_BOOTSTRAP == 1 << 11
    assert DroneState.COM_LOST == 1 << 13
    assert DroneState.VBAT_LOW == 1 << 15
    assert DroneState.CUTOUT == 1 << 22
    assert DroneState.COM_WATCHDOG == 1 << 30
    assert DroneState.EMERGENCY == 1 << 31


def test_ctrl_state_split() -> None:
    assert [int(s) for s in CtrlState] == list(range(10))
    word = make_ctrl_state(CtrlState.HOVERING, 3)
    assert word == (4 << 16) | 3
    assert split_ctrl_state(word) == (4, 3)
    assert NavdataDemo(ctrl_state=word).major_state is CtrlState.HOVERING
    assert NavdataDemo(ctrl_state=word).minor_state == 3
    assert NavdataDemo(ctrl_state=42 << 16).major_state is None
    with pytest.raises(CodecError):
        make_ctrl_state(1 << 16)


def test_decode_hand_built_demo_packet() -> None:
    packet = _hand_packet(DEMO_OPTION, state=int(DroneState.FLY | DroneState.NAVDATA_DEMO))
    nd = decode_navdata(packet)
    assert nd.state == DroneState.FLY | DroneState.NAVDATA_DEMO
    assert nd.sequence == 7
    assert nd.vision_flag == 0
    assert nd.unknown_options == ()
    demo = nd.demo
    assert demo is not None
    assert demo.major_state is CtrlState.FLYING
    assert demo.vbat_flying_percentage == 87
    assert (demo.theta, demo.phi, demo.psi) == (1500.0, -2500.0, 90000.0)
    assert demo.altitude == 1234
    assert (demo.vx, demo.vy, demo.vz) == (10.0, -20.0, 30.0)
    assert demo.num_frames == 5
    assert demo.detection_camera_rot == tuple(float(i) for i in range(9))
    assert demo.detection_camera_trans == (1.0, 2.0, 3.0)
    assert demo.detection_tag_index == 42
    assert demo.detection_camera_type == 131072
    assert demo.drone_camera_rot == tuple(float(i) for i in range(9, 18))
    assert demo.drone_camera_trans == (4.0, 5.0, 6.0)
    assert math.isclose(demo.pitch_rad, math.radians(1.5))
    assert math.isclose(demo.yaw_rad, math.pi / 2)
    assert demo.altitude_m == 1.234
    assert demo.velocity_m_s == (0.01, -0.02, 0.03)
    # The encoder produces the same bytes.
    assert encode_navdata(nd) == packet


def test_round_trip() -> None:
    nd = Navdata(
        DroneState.FLY | DroneState.COM_WATCHDOG | DroneState.EMERGENCY,
        123456,
        1,
        NavdataDemo(make_ctrl_state(CtrlState.LANDED), 50, 0.5, -0.25, 179000.0, 0, 1.5),
    )
    packet = encode_navdata(nd)
    assert len(packet) == 16 + 148 + 8
    assert decode_navdata(packet) == nd


def test_bootstrap_packet() -> None:
    packet = _hand_packet(b"", state=int(DroneState.NAVDATA_BOOTSTRAP), seq=1)
    assert len(packet) == 24
    nd = decode_navdata(packet)
    assert nd == Navdata(DroneState.NAVDATA_BOOTSTRAP, 1, 0, None, ())
    assert encode_navdata(nd) == packet


def test_real_bootstrap_capture() -> None:
    # A 24-byte packet from a drone in bootstrap mode, as captured with Wireshark
    # and posted on the Parrot developer forum (viewtopic.php?id=4546).
    packet = bytes.fromhex("88776655100c804f0100000000000000ffff0800a6020000")
    nd = decode_navdata(packet)
    assert nd.sequence == 1
    assert nd.demo is None
    assert nd.state == (
        DroneState.ALTITUDE
        | DroneState.NAVDATA_DEMO
        | DroneState.NAVDATA_BOOTSTRAP
        | DroneState.PIC_VERSION
        | DroneState.ATCODEC_THREAD_ON
        | DroneState.NAVDATA_THREAD_ON
        | DroneState.VIDEO_THREAD_ON
        | DroneState.ACQ_THREAD_ON
        | DroneState.COM_WATCHDOG
    )
    assert encode_navdata(nd) == packet


def test_unknown_option_skipped() -> None:
    time_opt = struct.pack("<HHI", 1, 8, 0xDEADBEEF)
    odd_opt = struct.pack("<HH", 28, 4 + 5) + b"\x01\x02\x03\x04\x05"  # newer firmware tag
    packet = _hand_packet(time_opt + DEMO_OPTION + odd_opt)
    nd = decode_navdata(packet)
    assert nd.demo is not None and nd.demo.altitude == 1234
    assert nd.unknown_options == (NavdataTag.TIME, 28)
    # An encoder-made packet with extra options decodes the same way.
    again = encode_navdata(nd, extra_options=[(1, b"\xef\xbe\xad\xde"), (28, b"\x01" * 5)])
    assert decode_navdata(again).unknown_options == (1, 28)


def test_empty_option_is_skipped() -> None:
    assert decode_navdata(_hand_packet(struct.pack("<HH", 9, 4))).unknown_options == (9,)


def _expect_error(packet: bytes, words: str) -> None:
    with pytest.raises(CodecError) as info:
        decode_navdata(packet)
    assert info.value.codec == "navdata"
    assert words in info.value.reason


def test_bad_checksum() -> None:
    packet = bytearray(_hand_packet(DEMO_OPTION))
    packet[30] ^= 0x01
    _expect_error(bytes(packet), "checksum mismatch")
    packet = bytearray(_hand_packet(DEMO_OPTION))
    packet[-1] ^= 0x80
    _expect_error(bytes(packet), "checksum mismatch")


def test_checksum_is_byte_sum_mod_2_32() -> None:
    assert navdata_checksum(b"\xff" * 4) == 1020
    assert navdata_checksum(b"") == 0


def test_bad_header() -> None:
    packet = bytearray(_hand_packet(b""))
    packet[0] = 0x89
    _expect_error(bytes(packet), "bad header")


def test_short_packets() -> None:
    _expect_error(b"", "shorter than the header")
    _expect_error(_hand_packet(b"")[:15], "shorter than the header")
    _expect_error(_hand_packet(b"")[:16], "missing checksum")
    _expect_error(_hand_packet(b"")[:18], "truncated option header")


def test_truncated_option() -> None:
    # Demo option announces 148 bytes but the packet ends sooner.
    body = struct.pack("<IIII", NAVDATA_HEADER, 0, 1, 0) + DEMO_OPTION[:100]
    _expect_error(body, "truncated")
    # Option that runs over the checksum.
    over = struct.pack("<HH", 5, 40) + b"\x00" * 8
    _expect_error(_hand_packet(over), "truncated")


@pytest.mark.parametrize("size", [0, 1, 3])
def test_option_size_below_four(size: int) -> None:
    _expect_error(_hand_packet(struct.pack("<HH", 7, size)), "size")


def test_wrong_demo_and_checksum_sizes() -> None:
    _expect_error(_hand_packet(struct.pack("<HH", 0, 8) + b"\x00" * 4), "demo option has size")
    body = struct.pack("<IIII", NAVDATA_HEADER, 0, 1, 0)
    bad_cks = body + struct.pack("<HHII", NAVDATA_CKS_TAG, 12, sum(body), 0)
    _expect_error(bad_cks, "checksum option has size")


def test_repeated_demo() -> None:
    _expect_error(_hand_packet(DEMO_OPTION + DEMO_OPTION), "repeated demo")


def test_bytes_after_checksum() -> None:
    _expect_error(_hand_packet(b"") + b"\x00", "after the checksum")


@pytest.mark.parametrize(
    "navdata",
    [
        Navdata(DroneState(0), -1),
        Navdata(DroneState(0), 2**32),
        Navdata(DroneState(0), 0, vision_flag=-1),
        Navdata(DroneState(0), 0, demo=NavdataDemo(altitude=2**31)),
        Navdata(DroneState(0), 0, demo=NavdataDemo(vbat_flying_percentage=-1)),
        Navdata(DroneState(0), 0, demo=NavdataDemo(theta=1e39)),
        Navdata(DroneState(0), 0, demo=NavdataDemo(drone_camera_trans=(0.0, 0.0))),
    ],
)
def test_encode_rejects(navdata: Navdata) -> None:
    with pytest.raises(CodecError):
        encode_navdata(navdata)


@pytest.mark.parametrize("tag", [0, 0xFFFF, -1, 0x10000])
def test_encode_rejects_reserved_or_bad_extra_tags(tag: int) -> None:
    with pytest.raises(CodecError):
        encode_navdata(Navdata(DroneState(0), 0), extra_options=[(tag, b"")])


# --------------------------------------------------------------------------- properties

f32 = st.floats(allow_nan=False, width=32)
u32 = st.integers(min_value=0, max_value=2**32 - 1)
demos = st.builds(
    NavdataDemo,
    u32,
    st.integers(min_value=0, max_value=100),
    f32,
    f32,
    f32,
    st.integers(min_value=-(2**31), max_value=2**31 - 1),
    f32,
    f32,
    f32,
    u32,
    st.tuples(*[f32] * 9),
    st.tuples(*[f32] * 3),
    u32,
    u32,
    st.tuples(*[f32] * 9),
    st.tuples(*[f32] * 3),
)
navdatas = st.builds(Navdata, u32.map(DroneState), u32, u32, st.none() | demos, st.just(()))
extras = st.lists(
    st.tuples(st.integers(min_value=1, max_value=0xFFFE), st.binary(max_size=40)), max_size=4
)


@FUZZ
@given(navdata=navdatas, extra=extras)
def test_round_trip_property(navdata: Navdata, extra: list[tuple[int, bytes]]) -> None:
    decoded = decode_navdata(encode_navdata(navdata, extra))
    assert decoded.unknown_options == tuple(tag for tag, _ in extra)
    assert decoded == Navdata(
        navdata.state, navdata.sequence, navdata.vision_flag, navdata.demo, decoded.unknown_options
    )


def _only_codec_error(data: bytes) -> None:
    try:
        nd = decode_navdata(data)
    except CodecError:
        return
    assert isinstance(nd, Navdata)


@FUZZ
@given(data=st.binary(max_size=400))
def test_fuzz_binary(data: bytes) -> None:
    _only_codec_error(data)


@FUZZ
@given(data=st.binary(max_size=200))
def test_fuzz_behind_valid_header(data: bytes) -> None:
    _only_codec_error(struct.pack("<IIII", NAVDATA_HEADER, 0, 0, 0) + data)


@FUZZ
@given(
    navdata=navdatas,
    extra=extras,
    edits=st.lists(
        st.tuples(st.integers(min_value=0), st.integers(min_value=0, max_value=255)),
        min_size=1,
        max_size=6,
    ),
    cut=st.integers(min_value=0),
    fix_checksum=st.booleans(),
)
def test_fuzz_mutated_packets(
    navdata: Navdata,
    extra: list[tuple[int, bytes]],
    edits: list[tuple[int, int]],
    cut: int,
    fix_checksum: bool,
) -> None:
    data = bytearray(encode_navdata(navdata, extra))
    for pos, byte in edits:
        data[pos % len(data)] = byte
    data = data[: len(data) - cut % 12]
    if fix_checksum and len(data) >= 24:
        # Re-seal so that mutations reach the option walker, not just the checksum.
        body = bytes(data[:-8])
        data = bytearray(body + struct.pack("<HHI", NAVDATA_CKS_TAG, 8, sum(body) % 2**32))
    _only_codec_error(bytes(data))
