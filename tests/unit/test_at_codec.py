"""AT command codec: SDK vectors, limits, packing, and fuzzing of the decoders."""

from __future__ import annotations

import contextlib
import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.ardrone import (
    MAX_DATAGRAM,
    AtCommand,
    AtSequencer,
    Calib,
    Comwdg,
    Config,
    ConfigIds,
    ControlMode,
    Ctrl,
    Ftrim,
    Pcmd,
    PcmdFlag,
    PcmdMag,
    Ref,
    UnknownCommand,
    decode_command,
    decode_datagram,
    decode_datagram_lenient,
    float_to_int32,
    int32_to_float,
    pack_encoded,
)
from shared.errors import CodecError

FUZZ = settings(deadline=None, max_examples=300)

# --------------------------------------------------------------------------- floats


@pytest.mark.parametrize(
    ("value", "wire"),
    [
        (0.5, 1056964608),
        (-0.5, -1090519040),
        (1.0, 1065353216),
        (-1.0, -1082130432),
        (0.1, 1036831949),
        (-0.8, -1085485875),
        (1e-7, 869711765),
        (-0.0, -2147483648),
        (0.0, 0),
    ],
)
def test_float_encoding_matches_sdk(value: float, wire: int) -> None:
    assert float_to_int32(value) == wire
    back = int32_to_float(wire)
    assert math.isclose(back, value, rel_tol=1e-7, abs_tol=0.0)
    assert math.copysign(1.0, back) == math.copysign(1.0, value)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e39, 10**400])
def test_float_encoding_rejects_non_finite_and_huge(value: float) -> None:
    with pytest.raises(CodecError):
        float_to_int32(value)


# --------------------------------------------------------------------------- vectors

REF_LAND = 290717696
REF_TAKEOFF = 290718208
REF_EMERGENCY = 290717952


@pytest.mark.parametrize(
    ("command", "seq", "wire"),
    [
        (Ref(takeoff=True), 1, b"AT*REF=1,290718208\r"),
        (Ref(), 2, b"AT*REF=2,290717696\r"),
        (Ref(emergency=True), 3, b"AT*REF=3,290717952\r"),
        (Pcmd.hover(), 4, b"AT*PCMD=4,0,0,0,0,0\r"),
        (
            Pcmd(True, -0.8, 0.5, -0.5, 1.0),
            5,
            b"AT*PCMD=5,1,-1085485875,1056964608,-1090519040,1065353216\r",
        ),
        (
            Pcmd(True, 0.1, -1.0, 0.0, 1e-7, combined_yaw=True),
            6,
            b"AT*PCMD=6,3,1036831949,-1082130432,0,869711765\r",
        ),
        (
            PcmdMag(True, 0.0, 0.0, 0.5, 0.0, -0.5, 0.1, absolute_control=True),
            7,
            b"AT*PCMD_MAG=7,5,0,0,1056964608,0,-1090519040,1036831949\r",
        ),
        (Ftrim(), 8, b"AT*FTRIM=8\r"),
        (Calib(0), 9, b"AT*CALIB=9,0\r"),
        (
            Config("general:navdata_demo", "TRUE"),
            10,
            b'AT*CONFIG=10,"general:navdata_demo","TRUE"\r',
        ),
        (
            ConfigIds("d2e081a3", "be27e2e4", "d87f7e0c"),
            11,
            b'AT*CONFIG_IDS=11,"d2e081a3","be27e2e4","d87f7e0c"\r',
        ),
        (Ctrl(ControlMode.ACK_CONTROL_MODE), 12, b"AT*CTRL=12,5,0\r"),
        (Ctrl(ControlMode.CFG_GET_CONTROL_MODE), 13, b"AT*CTRL=13,4,0\r"),
        (Comwdg(), 14, b"AT*COMWDG=14\r"),
        (UnknownCommand("LED", (2, 1073741824, 1)), 15, b"AT*LED=15,2,1073741824,1\r"),
    ],
)
def test_vectors_encode_and_decode(command: AtCommand, seq: int, wire: bytes) -> None:
    assert command.encode(seq) == wire
    got_seq, got = decode_command(wire)
    assert got_seq == seq
    assert got == command or got.encode(seq) == wire  # float32 rounding of 0.1 etc.
    assert got.encode(seq) == wire


def test_ref_values() -> None:
    assert Ref(takeoff=True).value == REF_TAKEOFF
    assert Ref(takeoff=False).value == REF_LAND
    assert Ref(emergency=True).value == REF_EMERGENCY
    assert decode_command(b"AT*REF=1,290718208\r")[1] == Ref(takeoff=True)
    assert decode_command(b"AT*REF=1,290717952\r")[1] == Ref(emergency=True)
    # Bits 8 and 9 are what matters; the base bits are not checked on receipt.
    assert decode_command(b"AT*REF=1,512\r")[1] == Ref(takeoff=True)


def test_pcmd_flag_and_decode_values() -> None:
    cmd = Pcmd(True, 0.25, -0.5, 0.75, -1.0)
    assert cmd.flag == PcmdFlag.PROGRESSIVE
    seq, back = decode_command(cmd.encode(42))
    assert seq == 42
    assert back == cmd  # these values are exact in float32
    assert Pcmd(True, 0, 0, 0, 0, True, True).flag == 7


def test_config_of_typed_values() -> None:
    assert Config.of("general:navdata_demo", True).value == "TRUE"
    assert Config.of("general:navdata_demo", False).value == "FALSE"
    assert Config.of("control:altitude_max", 3000).value == "3000"
    assert Config.of("control:euler_angle_max", 0.25).value == "0.25"
    with pytest.raises(CodecError):
        Config.of("control:euler_angle_max", math.nan)


def test_string_with_comma_survives() -> None:
    wire = Config("custom:session_desc", "a,b c").encode(3)
    assert decode_command(wire) == (3, Config("custom:session_desc", "a,b c"))


# --------------------------------------------------------------------------- terminators


@pytest.mark.parametrize("term", [b"\r", b"\n", b"\r\n"])
def test_decoder_accepts_cr_lf_crlf(term: bytes) -> None:
    data = b"AT*REF=1,290718208" + term + b"AT*COMWDG=2" + term
    assert decode_datagram(data) == [(1, Ref(takeoff=True)), (2, Comwdg())]


def test_decode_command_terminator_optional() -> None:
    assert decode_command(b"AT*COMWDG=2") == (2, Comwdg())


def test_trailing_comma_tolerated() -> None:
    # The old developer guide and several clients send "AT*FTRIM=<seq>,".
    assert decode_command(b"AT*FTRIM=5,\r") == (5, Ftrim())
    assert decode_command(b"AT*CALIB=5,0,\r") == (5, Calib(0))


def test_ctrl_without_second_argument() -> None:
    assert decode_command(b"AT*CTRL=5,0\r") == (5, Ctrl(0, 0))


def test_empty_datagram() -> None:
    assert decode_datagram(b"") == []


# --------------------------------------------------------------------------- rejects


@pytest.mark.parametrize(
    "bad",
    [
        Pcmd(True, math.nan, 0, 0, 0),
        Pcmd(True, 0, math.inf, 0, 0),
        Pcmd(True, 0, 0, -math.inf, 0),
        Pcmd(True, 0, 0, 0, 1.0001),
        Pcmd(True, -1.5, 0, 0, 0),
        PcmdMag(True, 0, 0, 0, 0, 2.0, 0),
        PcmdMag(True, 0, 0, 0, 0, 0, math.nan),
        Config('key"x', "v"),
        Config("key", "v\r"),
        Config("key", "é"),
        ConfigIds("a", "b", "c\n"),
        Ctrl(2**31),
        Calib(-(2**31) - 1),
        UnknownCommand("REF", (1,)),
        UnknownCommand("lower", ()),
        UnknownCommand("X", ('"',)),
    ],
)
def test_encode_rejects(bad: AtCommand) -> None:
    with pytest.raises(CodecError):
        bad.encode(1)


@pytest.mark.parametrize("seq", [-1, 2**31])
def test_encode_rejects_bad_seq(seq: int) -> None:
    with pytest.raises(CodecError):
        Comwdg().encode(seq)


@pytest.mark.parametrize(
    ("wire", "name"),
    [
        (b"AT*PCMD=1,1,0,0,0\r", "PCMD"),  # missing an argument
        (b"AT*PCMD=1,8,0,0,0,0\r", "PCMD"),  # unknown flag bit
        (b"AT*PCMD=1,1,2143289344,0,0,0\r", "PCMD"),  # NaN
        (b"AT*PCMD=1,1,1073741824,0,0,0\r", "PCMD"),  # 2.0
        (b"AT*PCMD=1,1,0.5,0,0,0\r", "PCMD"),  # decimal float, not the SDK's
        (b'AT*REF=1,"x"\r', "REF"),
        (b"AT*REF=1,2147483648\r", "REF"),  # beyond int32
        (b"AT*CONFIG=1,general:navdata_demo,TRUE\r", "CONFIG"),  # unquoted
        (b'AT*CONFIG=1,"a"\r', "CONFIG"),
        (b"AT*COMWDG=1,2\r", "COMWDG"),
        (b"AT*COMWDG\r", "COMWDG"),  # no sequence number
        (b"AT*COMWDG=-1\r", "COMWDG"),
        (b"AT*REF=1,,290718208\r", "REF"),
    ],
)
def test_decode_rejects_and_names_command(wire: bytes, name: str) -> None:
    with pytest.raises(CodecError) as info:
        decode_command(wire)
    assert info.value.codec == "at"
    assert f"AT*{name}" in info.value.reason


@pytest.mark.parametrize("wire", [b"", b"\r", b"REF=1,2\r", b"AT*=1\r", b"AT*ref=1\r"])
def test_decode_rejects_garbage(wire: bytes) -> None:
    with pytest.raises(CodecError):
        decode_command(wire)


def test_datagram_strict_and_lenient() -> None:
    data = b"AT*REF=1,290718208\rAT*PCMD=2,1,0\rAT*COMWDG=3\rAT*FTRIM=4"
    with pytest.raises(CodecError) as info:
        decode_datagram(data)
    assert "command 1" in info.value.reason
    assert "AT*PCMD" in info.value.reason
    good, errors = decode_datagram_lenient(data)
    assert good == [(1, Ref(takeoff=True)), (3, Comwdg())]
    assert len(errors) == 2
    assert "AT*PCMD" in errors[0].reason
    assert "unterminated" in errors[1].reason


# --------------------------------------------------------------------------- sequencing


def test_sequencer_starts_at_one_and_rises() -> None:
    seq = AtSequencer()
    assert seq.next_seq == 1
    assert seq.encode(Comwdg()) == b"AT*COMWDG=1\r"
    datagrams = seq.pack([Ref(takeoff=True), Pcmd.hover()])
    assert datagrams == [b"AT*REF=2,290718208\rAT*PCMD=3,0,0,0,0,0\r"]
    assert seq.next_seq == 4
    numbers = [s for d in datagrams for s, _ in decode_datagram(d)]
    assert numbers == [2, 3]


def test_sequencer_failure_uses_no_numbers() -> None:
    seq = AtSequencer()
    with pytest.raises(CodecError):
        seq.pack([Comwdg(), Pcmd(True, math.nan, 0, 0, 0)])
    with pytest.raises(CodecError):
        seq.encode(Pcmd(True, 2.0, 0, 0, 0))
    assert seq.next_seq == 1


def test_pack_fills_datagrams_without_splitting() -> None:
    seq = AtSequencer()
    commands = [Pcmd(True, -0.8, 0.5, -0.5, 0.1) for _ in range(100)]
    datagrams = seq.pack(commands)
    assert len(datagrams) > 1
    assert all(len(d) <= MAX_DATAGRAM for d in datagrams)
    decoded = [pair for d in datagrams for pair in decode_datagram(d)]
    assert [s for s, _ in decoded] == list(range(1, 101))
    # Greedy: no datagram could have taken the next datagram's first command.
    for first, second in itertools.pairwise(datagrams):
        next_len = second.index(b"\r") + 1
        assert len(first) + next_len > MAX_DATAGRAM


def test_pack_exact_limit() -> None:
    one = b"X" * 511 + b"\r"
    assert pack_encoded([one, one]) == [one + one]  # exactly 1024 bytes
    assert pack_encoded([one, one, b"\r"]) == [one + one, b"\r"]
    with pytest.raises(CodecError):
        pack_encoded([b"Y" * 1024 + b"\r"])


def test_pack_rejects_single_oversized_command() -> None:
    seq = AtSequencer()
    with pytest.raises(CodecError):
        seq.pack([Comwdg(), Config("custom:x", "v" * 1100)])
    assert seq.next_seq == 1


def test_sequencer_exhaustion() -> None:
    seq = AtSequencer(first=2**31 - 1)
    seq.encode(Comwdg())
    with pytest.raises(CodecError):
        seq.encode(Comwdg())


# --------------------------------------------------------------------------- properties

units = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, width=32)
ascii_text = st.text(
    alphabet=st.characters(min_codepoint=0x20, max_codepoint=0x7E, exclude_characters='"'),
    max_size=40,
)
seqs = st.integers(min_value=0, max_value=2**31 - 1)
int32s = st.integers(min_value=-(2**31), max_value=2**31 - 1)

commands = st.one_of(
    st.builds(Ref, st.booleans(), st.booleans()),
    st.builds(Pcmd, st.booleans(), units, units, units, units, st.booleans(), st.booleans()),
    st.builds(
        PcmdMag,
        st.booleans(),
        units,
        units,
        units,
        units,
        units,
        st.floats(allow_nan=False, allow_infinity=False, width=32),
        st.booleans(),
        st.booleans(),
    ),
    st.just(Ftrim()),
    st.builds(Calib, int32s),
    st.builds(Config, ascii_text, ascii_text),
    st.builds(ConfigIds, ascii_text, ascii_text, ascii_text),
    st.builds(Ctrl, int32s, int32s),
    st.just(Comwdg()),
    st.builds(
        UnknownCommand,
        st.sampled_from(["LED", "ANIM", "PMODE", "MISC", "X_2"]),
        st.lists(st.one_of(int32s, ascii_text), max_size=4).map(tuple),
    ),
)


@FUZZ
@given(command=commands, seq=seqs)
def test_round_trip(command: AtCommand, seq: int) -> None:
    wire = command.encode(seq)
    assert wire.endswith(b"\r")
    assert decode_command(wire) == (seq, command)


@FUZZ
@given(cmds=st.lists(commands, max_size=60))
def test_pack_round_trip(cmds: list[AtCommand]) -> None:
    seq = AtSequencer()
    datagrams = seq.pack(cmds)
    assert all(len(d) <= MAX_DATAGRAM for d in datagrams)
    decoded = [pair for d in datagrams for pair in decode_datagram(d)]
    assert decoded == list(zip(range(1, len(cmds) + 1), cmds, strict=True))


def _decoders_only_raise_codec_error(data: bytes) -> None:
    for decoder in (decode_command, decode_datagram):
        with contextlib.suppress(CodecError):
            decoder(data)
    good, errors = decode_datagram_lenient(data)
    assert all(isinstance(e, CodecError) for e in errors)
    for seq, command in good:
        assert command.encode(seq)  # whatever decodes re-encodes


@FUZZ
@given(data=st.binary(max_size=300))
def test_fuzz_binary(data: bytes) -> None:
    _decoders_only_raise_codec_error(data)


alphabet = st.sampled_from(list(b'AT*=,"-0123456789\r\nREFPCMD_GCONFIGTRLWD \x00\xff'))


@FUZZ
@given(data=st.lists(alphabet, max_size=120).map(bytes))
def test_fuzz_at_alphabet(data: bytes) -> None:
    _decoders_only_raise_codec_error(data)


@FUZZ
@given(
    cmds=st.lists(commands, min_size=1, max_size=5),
    edits=st.lists(
        st.tuples(st.integers(min_value=0), st.integers(min_value=0, max_value=255), st.booleans()),
        min_size=1,
        max_size=6,
    ),
)
def test_fuzz_mutated_datagrams(cmds: list[AtCommand], edits: list[tuple[int, int, bool]]) -> None:
    data = bytearray(b"".join(AtSequencer().pack(cmds)))
    for pos, byte, insert in edits:
        i = pos % (len(data) + 1)
        if insert or i == len(data):
            data.insert(i, byte)
        else:
            data[i] = byte
    _decoders_only_raise_codec_error(bytes(data))
