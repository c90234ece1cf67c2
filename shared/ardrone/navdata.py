"""Navdata codec of the AR.Drone 2.0 SDK (ARDroneLib): the drone's telemetry.

The drone sends one UDP datagram per navdata cycle from its port 5554 to the
client that sent :data:`NAVDATA_START` there. All fields are little-endian::

    uint32 header        0x55667788
    uint32 drone state   DroneState bits
    uint32 sequence      rises by one per packet
    uint32 vision flag
    options...           uint16 tag, uint16 size (incl. this 4-byte header), payload
    checksum option      tag 0xFFFF, size 8, uint32 sum of all preceding bytes

A bootstrap packet (before ``general:navdata_demo`` is configured) holds only
the header and the checksum option.

Layouts follow ``ARDroneLib/Soft/Common/navdata_common.h`` (structures,
checksum), ``navdata_keys.h`` (tag order), ``config.h`` (state bits) and
``control_states.h`` (``ctrl_state``); the checksum rule is the one of
``ardrone_navdata_compute_cks`` in ``ardrone_tool/Navdata/ardrone_navdata_client.c``.
See ``docs/protocol.md``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag

from shared.errors import CodecError

__all__ = [
    "NAVDATA_CKS_SIZE",
    "NAVDATA_CKS_TAG",
    "NAVDATA_DEMO_SIZE",
    "NAVDATA_DEMO_TAG",
    "NAVDATA_HEADER",
    "NAVDATA_PORT",
    "NAVDATA_START",
    "CtrlState",
    "DroneState",
    "Navdata",
    "NavdataDemo",
    "NavdataTag",
    "decode_navdata",
    "encode_navdata",
    "make_ctrl_state",
    "navdata_checksum",
    "split_ctrl_state",
]

CODEC = "navdata"
"""The ``codec`` of every :class:`CodecError` raised here."""

NAVDATA_PORT = 5554
"""UDP port the drone sends navdata from (and listens on for the start packet)."""
NAVDATA_START = b"\x01\x00\x00\x00"
"""What a client sends to the drone's navdata port to (re)start the stream."""
NAVDATA_HEADER = 0x55667788
"""First uint32 of every navdata packet."""
NAVDATA_DEMO_TAG = 0
NAVDATA_DEMO_SIZE = 148
"""Size of the demo option including its 4-byte option header."""
NAVDATA_CKS_TAG = 0xFFFF
NAVDATA_CKS_SIZE = 8

_U32_MAX = 2**32 - 1
_I32_MIN, _I32_MAX = -(2**31), 2**31 - 1

_HEADER = struct.Struct("<IIII")
_OPTION = struct.Struct("<HH")
# navdata_demo_t after tag/size: ctrl_state, vbat_flying_percentage, theta, phi,
# psi, altitude (int32), vx, vy, vz, num_frames, detection_camera_rot (matrix33),
# detection_camera_trans (vector31), detection_tag_index, detection_camera_type,
# drone_camera_rot (matrix33), drone_camera_trans (vector31).
_DEMO = struct.Struct("<IIfffifffI9f3fII9f3f")
_CKS = struct.Struct("<I")
assert _OPTION.size + _DEMO.size == NAVDATA_DEMO_SIZE
assert _OPTION.size + _CKS.size == NAVDATA_CKS_SIZE


class DroneState(IntFlag):
    """The drone state word (``def_ardrone_state_mask_t`` in ``config.h``).

    Names drop the SDK's ``ARDRONE_`` prefix and ``_MASK`` suffix.
    """

    FLY = 1 << 0
    """0 landed, 1 flying."""
    VIDEO = 1 << 1
    """Video enabled."""
    VISION = 1 << 2
    """Vision enabled."""
    CONTROL = 1 << 3
    """Control algorithm: 0 Euler angles, 1 angular speed."""
    ALTITUDE = 1 << 4
    """Altitude control active."""
    USER_FEEDBACK_START = 1 << 5
    """Start button state."""
    COMMAND = 1 << 6
    """Control command ACK (e.g. a CONFIG was received); cleared by CTRL mode 5."""
    CAMERA = 1 << 7
    """Camera ready."""
    TRAVELLING = 1 << 8
    """Travelling enabled (later SDKs call this bit FLYING_CAMERA)."""
    USB = 1 << 9
    """USB key ready."""
    NAVDATA_DEMO = 1 << 10
    """1 only navdata demo is sent, 0 all navdata."""
    NAVDATA_BOOTSTRAP = 1 << 11
    """1 no navdata options are sent (bootstrap mode)."""
    MOTORS = 1 << 12
    """Motors problem."""
    COM_LOST = 1 << 13
    """Communication lost."""
    SOFTWARE_FAULT = 1 << 14
    """Software fault detected: land as soon as possible."""
    VBAT_LOW = 1 << 15
    """Battery too low."""
    USER_EL = 1 << 16
    """User emergency landing on."""
    TIMER_ELAPSED = 1 << 17
    """Timer elapsed."""
    MAGNETO_NEEDS_CALIB = 1 << 18
    """Magnetometer needs calibration."""
    ANGLES_OUT_OF_RANGE = 1 << 19
    """Angles out of range."""
    WIND = 1 << 20
    """Too much wind."""
    ULTRASOUND = 1 << 21
    """Ultrasonic sensor deaf."""
    CUTOUT = 1 << 22
    """Cutout system detected."""
    PIC_VERSION = 1 << 23
    """PIC version number OK."""
    ATCODEC_THREAD_ON = 1 << 24
    """ATCodec thread on."""
    NAVDATA_THREAD_ON = 1 << 25
    """Navdata thread on."""
    VIDEO_THREAD_ON = 1 << 26
    """Video thread on."""
    ACQ_THREAD_ON = 1 << 27
    """Acquisition thread on."""
    CTRL_WATCHDOG = 1 << 28
    """Delay in control execution (> 5 ms)."""
    ADC_WATCHDOG = 1 << 29
    """Delay in uart2 dsr (> 5 ms)."""
    COM_WATCHDOG = 1 << 30
    """Communication watchdog: no command for a while (send AT*COMWDG)."""
    EMERGENCY = 1 << 31
    """Emergency (motors cut)."""


class CtrlState(IntEnum):
    """Major control state, the high 16 bits of ``ctrl_state`` (``CTRL_STATES``)."""

    DEFAULT = 0
    INIT = 1
    LANDED = 2
    FLYING = 3
    HOVERING = 4
    TEST = 5
    TRANS_TAKEOFF = 6
    TRANS_GOTOFIX = 7
    TRANS_LANDING = 8
    TRANS_LOOPING = 9


class NavdataTag(IntEnum):
    """Option tags, in the order of ``navdata_keys.h`` (checksum is 0xFFFF)."""

    DEMO = 0
    TIME = 1
    RAW_MEASURES = 2
    PHYS_MEASURES = 3
    GYROS_OFFSETS = 4
    EULER_ANGLES = 5
    REFERENCES = 6
    TRIMS = 7
    RC_REFERENCES = 8
    PWM = 9
    ALTITUDE = 10
    VISION_RAW = 11
    VISION_OF = 12
    VISION = 13
    VISION_PERF = 14
    TRACKERS_SEND = 15
    VISION_DETECT = 16
    WATCHDOG = 17
    ADC_DATA_FRAME = 18
    VIDEO_STREAM = 19
    GAMES = 20
    PRESSURE_RAW = 21
    MAGNETO = 22
    WIND_SPEED = 23
    KALMAN_PRESSURE = 24
    HDVIDEO_STREAM = 25
    WIFI = 26
    ZIMMU_3000 = 27
    CKS = 0xFFFF


def split_ctrl_state(ctrl_state: int) -> tuple[int, int]:
    """``(major, minor)`` of a ``ctrl_state`` word: its high and low 16 bits."""
    return (ctrl_state >> 16) & 0xFFFF, ctrl_state & 0xFFFF


def make_ctrl_state(major: int, minor: int = 0) -> int:
    """The ``ctrl_state`` word for a major state (:class:`CtrlState`) and minor state.

    Raises:
        CodecError: either part does not fit in 16 bits.
    """
    if not (0 <= major <= 0xFFFF and 0 <= minor <= 0xFFFF):
        raise CodecError(CODEC, f"ctrl_state parts ({major}, {minor}) must fit in 16 bits")
    return (major << 16) | minor


_ZERO9: tuple[float, ...] = (0.0,) * 9
_ZERO3: tuple[float, ...] = (0.0,) * 3


@dataclass(frozen=True, slots=True)
class NavdataDemo:
    """The ``navdata_demo_t`` option, raw fields in the SDK's units.

    Args:
        ctrl_state: control state word: major state << 16 | minor state.
        vbat_flying_percentage: battery charge, percent (the SDK comment's
            "mV" is wrong; every client reads it as 0-100).
        theta: pitch, millidegrees.
        phi: roll, millidegrees.
        psi: yaw, millidegrees.
        altitude: altitude, millimetres (the SDK comment says centimetres;
            clients and the drone use mm).
        vx, vy, vz: estimated velocity in the drone frame, mm/s.
        num_frames: streamed frame index (unused).
        detection_camera_rot: 3x3 row-major, deprecated.
        detection_camera_trans: 3-vector, deprecated.
        detection_tag_index: deprecated.
        detection_camera_type: type of tag searched in detection.
        drone_camera_rot: 3x3 row-major, deprecated.
        drone_camera_trans: 3-vector, deprecated.
    """

    ctrl_state: int = 0
    vbat_flying_percentage: int = 0
    theta: float = 0.0
    phi: float = 0.0
    psi: float = 0.0
    altitude: int = 0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    num_frames: int = 0
    detection_camera_rot: tuple[float, ...] = field(default=_ZERO9)
    detection_camera_trans: tuple[float, ...] = field(default=_ZERO3)
    detection_tag_index: int = 0
    detection_camera_type: int = 0
    drone_camera_rot: tuple[float, ...] = field(default=_ZERO9)
    drone_camera_trans: tuple[float, ...] = field(default=_ZERO3)

    def __post_init__(self) -> None:
        for name in (
            "detection_camera_rot",
            "detection_camera_trans",
            "drone_camera_rot",
            "drone_camera_trans",
        ):
            value = getattr(self, name)
            if not isinstance(value, tuple):
                object.__setattr__(self, name, tuple(value))

    @property
    def major_state(self) -> CtrlState | None:
        """The major control state, or None when the drone sends an unknown one."""
        major = split_ctrl_state(self.ctrl_state)[0]
        try:
            return CtrlState(major)
        except ValueError:
            return None

    @property
    def minor_state(self) -> int:
        """The minor control state (meaning depends on the major state)."""
        return split_ctrl_state(self.ctrl_state)[1]

    @property
    def pitch_rad(self) -> float:
        """``theta`` in radians."""
        return math.radians(self.theta / 1000.0)

    @property
    def roll_rad(self) -> float:
        """``phi`` in radians."""
        return math.radians(self.phi / 1000.0)

    @property
    def yaw_rad(self) -> float:
        """``psi`` in radians."""
        return math.radians(self.psi / 1000.0)

    @property
    def altitude_m(self) -> float:
        """``altitude`` in metres."""
        return self.altitude / 1000.0

    @property
    def velocity_m_s(self) -> tuple[float, float, float]:
        """``(vx, vy, vz)`` in m/s, drone frame."""
        return self.vx / 1000.0, self.vy / 1000.0, self.vz / 1000.0


@dataclass(frozen=True, slots=True)
class Navdata:
    """One decoded navdata packet.

    Args:
        state: the drone state word.
        sequence: packet sequence number.
        vision_flag: the header's vision flag (``vision_defined``).
        demo: the demo option, None when absent (bootstrap packets).
        unknown_options: tags of the options skipped, in packet order. Only
            :func:`decode_navdata` fills it; :func:`encode_navdata` ignores it
            (pass payloads as ``extra_options`` there).
    """

    state: DroneState
    sequence: int
    vision_flag: int = 0
    demo: NavdataDemo | None = None
    unknown_options: tuple[int, ...] = ()


def navdata_checksum(data: bytes) -> int:
    """The SDK checksum: the sum of all bytes, modulo 2**32."""
    return sum(data) & _U32_MAX


def _check_uint(what: str, value: int, bits: int = 32) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < (1 << bits):
        raise CodecError(CODEC, f"{what} {value!r} is not a uint{bits}")
    return int(value)


def _encode_demo(demo: NavdataDemo) -> bytes:
    if not isinstance(demo.altitude, int) or not _I32_MIN <= demo.altitude <= _I32_MAX:
        raise CodecError(CODEC, f"demo altitude {demo.altitude!r} is not an int32")
    for name, length in (
        ("detection_camera_rot", 9),
        ("detection_camera_trans", 3),
        ("drone_camera_rot", 9),
        ("drone_camera_trans", 3),
    ):
        if len(getattr(demo, name)) != length:
            raise CodecError(CODEC, f"demo {name} must have {length} values")
    try:
        payload = _DEMO.pack(
            _check_uint("demo ctrl_state", demo.ctrl_state),
            _check_uint("demo vbat_flying_percentage", demo.vbat_flying_percentage),
            demo.theta,
            demo.phi,
            demo.psi,
            demo.altitude,
            demo.vx,
            demo.vy,
            demo.vz,
            _check_uint("demo num_frames", demo.num_frames),
            *demo.detection_camera_rot,
            *demo.detection_camera_trans,
            _check_uint("demo detection_tag_index", demo.detection_tag_index),
            _check_uint("demo detection_camera_type", demo.detection_camera_type),
            *demo.drone_camera_rot,
            *demo.drone_camera_trans,
        )
    except (struct.error, OverflowError, TypeError) as exc:
        raise CodecError(CODEC, f"demo option cannot be packed: {exc}") from None
    return _OPTION.pack(NAVDATA_DEMO_TAG, NAVDATA_DEMO_SIZE) + payload


def encode_navdata(navdata: Navdata, extra_options: Iterable[tuple[int, bytes]] = ()) -> bytes:
    """Encode a packet: header, the demo option (if any), ``extra_options``, checksum.

    Args:
        navdata: the packet; its ``unknown_options`` are not encoded.
        extra_options: ``(tag, payload)`` of further options, written after the
            demo option; ``payload`` excludes the 4-byte option header.

    Raises:
        CodecError: a field is out of range, or an extra option uses the demo or
            checksum tag or is too long.
    """
    parts = [
        _HEADER.pack(
            NAVDATA_HEADER,
            _check_uint("state", int(navdata.state)),
            _check_uint("sequence", navdata.sequence),
            _check_uint("vision_flag", navdata.vision_flag),
        )
    ]
    if navdata.demo is not None:
        parts.append(_encode_demo(navdata.demo))
    for tag, payload in extra_options:
        _check_uint("option tag", tag, 16)
        if tag in (NAVDATA_DEMO_TAG, NAVDATA_CKS_TAG):
            raise CodecError(CODEC, f"extra option may not use tag {tag:#x}")
        size = _OPTION.size + len(payload)
        if size > 0xFFFF:
            raise CodecError(CODEC, f"option {tag} of {size} bytes exceeds 65535")
        parts.append(_OPTION.pack(tag, size) + bytes(payload))
    body = b"".join(parts)
    return (
        body + _OPTION.pack(NAVDATA_CKS_TAG, NAVDATA_CKS_SIZE) + _CKS.pack(navdata_checksum(body))
    )


def _decode_demo(data: bytes, offset: int) -> NavdataDemo:
    v = _DEMO.unpack_from(data, offset)
    return NavdataDemo(
        ctrl_state=v[0],
        vbat_flying_percentage=v[1],
        theta=v[2],
        phi=v[3],
        psi=v[4],
        altitude=v[5],
        vx=v[6],
        vy=v[7],
        vz=v[8],
        num_frames=v[9],
        detection_camera_rot=tuple(v[10:19]),
        detection_camera_trans=tuple(v[19:22]),
        detection_tag_index=v[22],
        detection_camera_type=v[23],
        drone_camera_rot=tuple(v[24:33]),
        drone_camera_trans=tuple(v[33:36]),
    )


def decode_navdata(data: bytes) -> Navdata:
    """Decode and verify one navdata packet.

    Unknown options are skipped by their size; their tags are kept in
    ``unknown_options``. The checksum option must be the last one.

    Raises:
        CodecError: bad header, truncated header or option, option size < 4,
            demo or checksum option of the wrong size, repeated demo option,
            missing checksum, bytes after the checksum, or checksum mismatch.
    """
    raw = bytes(data)
    if len(raw) < _HEADER.size:
        raise CodecError(CODEC, f"packet of {len(raw)} bytes is shorter than the header")
    header, state, sequence, vision = _HEADER.unpack_from(raw, 0)
    if header != NAVDATA_HEADER:
        raise CodecError(CODEC, f"bad header {header:#010x}")
    demo: NavdataDemo | None = None
    unknown: list[int] = []
    offset = _HEADER.size
    while True:
        if offset + _OPTION.size > len(raw):
            if offset == len(raw):
                raise CodecError(CODEC, "missing checksum option")
            raise CodecError(CODEC, f"truncated option header at offset {offset}")
        tag, size = _OPTION.unpack_from(raw, offset)
        if size < _OPTION.size:
            raise CodecError(CODEC, f"option {tag} at offset {offset} has size {size} < 4")
        if offset + size > len(raw):
            raise CodecError(CODEC, f"option {tag} at offset {offset} of size {size} is truncated")
        if tag == NAVDATA_CKS_TAG:
            if size != NAVDATA_CKS_SIZE:
                raise CodecError(CODEC, f"checksum option has size {size}, not 8")
            if offset + size != len(raw):
                raise CodecError(
                    CODEC, f"{len(raw) - offset - size} bytes after the checksum option"
                )
            (sent,) = _CKS.unpack_from(raw, offset + _OPTION.size)
            computed = navdata_checksum(raw[:offset])
            if sent != computed:
                raise CodecError(
                    CODEC, f"checksum mismatch: packet says {sent}, computed {computed}"
                )
            break
        if tag == NAVDATA_DEMO_TAG:
            if size != NAVDATA_DEMO_SIZE:
                raise CodecError(CODEC, f"demo option has size {size}, not 148")
            if demo is not None:
                raise CodecError(CODEC, "repeated demo option")
            demo = _decode_demo(raw, offset + _OPTION.size)
        else:
            unknown.append(tag)
        offset += size
    return Navdata(DroneState(state), sequence, vision, demo, tuple(unknown))
