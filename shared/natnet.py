"""Pure codec of OptiTrack's NatNet packets: the ones a Motive server sends.

Every packet is a little-endian ``uint16`` message id, a ``uint16`` payload
size and the payload. Encoded here: ``NAT_SERVERINFO`` (the answer to
``NAT_CONNECT``), ``NAT_MODELDEF`` (rigid-body descriptions) and
``NAT_FRAMEOFDATA`` (rigid bodies only) in the layouts of NatNet 3.0, 3.1, 4.0
and 4.1, the ones libmotioncapture 1.1's optitrack backend reads. Decoded: a
packet's header. The simulator's NatNet server (``services/sim/natnet.py``)
sends these packets; `wingman mocap` pings a server with them before
libmotioncapture connects (``services/mocap/sources.py``). Layouts:
``docs/mocap.md``.

No sockets, no clocks: values in, bytes out. A value that does not fit the
wire (a payload over 64 KiB, a name of 256 bytes or more) is a ValueError.
"""

from __future__ import annotations

import socket
import struct
from collections.abc import Sequence
from dataclasses import dataclass

# NatNet message ids.
NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST = 2
NAT_RESPONSE = 3
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_REQUEST_FRAMEOFDATA = 6
NAT_FRAMEOFDATA = 7
NAT_MESSAGESTRING = 8
NAT_DISCONNECT = 9
NAT_KEEPALIVE = 10
NAT_ECHOREQUEST = 12
NAT_ECHORESPONSE = 13
NAT_UNRECOGNIZED_REQUEST = 100

DATASET_RIGIDBODY = 1
RB_TRACKING_VALID = 0x01
MAX_NAME = 256
#: Ticks per second of the high-resolution timestamps: nanoseconds.
CLOCK_HZ = 1_000_000_000
SUPPORTED_VERSIONS: tuple[tuple[int, int], ...] = ((3, 0), (3, 1), (4, 0), (4, 1))
DEFAULT_GROUP = "239.255.42.99"
APP_NAME = b"Wingman sim (NatNet)"
APP_VERSION = (3, 1, 0, 0)

_HEADER = struct.Struct("<HH")


def packet(message_id: int, payload: bytes) -> bytes:
    """One packet: the header (message id, payload size), then ``payload``."""
    if len(payload) > 0xFFFF:
        raise ValueError(f"NatNet payload of {len(payload)} bytes does not fit one packet")
    return _HEADER.pack(message_id, len(payload)) + payload


def message_id(data: bytes) -> int | None:
    """The message id of a received datagram; None if it is shorter than a header."""
    if len(data) < _HEADER.size:
        return None
    return int(_HEADER.unpack_from(data)[0])


def rigid_body_name(text: str) -> bytes:
    """``text`` as the wire's NUL-terminated name (ValueError if it cannot be one)."""
    raw = text.encode("utf-8")
    if len(raw) >= MAX_NAME or b"\0" in raw:
        raise ValueError(f"rigid-body name {text!r} is too long or has a NUL")
    return raw + b"\0"


def _sized(version: tuple[int, int], body: bytes) -> bytes:
    """NatNet 4.1 and later put a byte count before each section and description."""
    return struct.pack("<i", len(body)) + body if version >= (4, 1) else body


def _section(version: tuple[int, int], count: int, body: bytes = b"") -> bytes:
    return struct.pack("<i", count) + _sized(version, body)


def server_info_packet(
    version: tuple[int, int],
    data_port: int,
    multicast: bool,
    group: str = DEFAULT_GROUP,
    clock_hz: int = CLOCK_HZ,
) -> bytes:
    """``NAT_SERVERINFO``: sender name and versions, clock, data port, transport."""
    payload = (
        APP_NAME.ljust(MAX_NAME, b"\0")
        + bytes(APP_VERSION)
        + bytes((version[0], version[1], 0, 0))
        + struct.pack("<QH?", clock_hz, data_port, multicast)
        + socket.inet_aton(group)
    )
    return packet(NAT_SERVERINFO, payload)


def model_def_packet(version: tuple[int, int], bodies: Sequence[tuple[int, str]]) -> bytes:
    """``NAT_MODELDEF``: one rigid-body description per (id, name), no markers."""
    datasets = b""
    for ident, name in bodies:
        desc = rigid_body_name(name) + struct.pack("<ii3f", ident, -1, 0.0, 0.0, 0.0)
        if version >= (3, 0):
            desc += struct.pack("<i", 0)  # markers: none (positions, labels, names follow each)
        datasets += struct.pack("<i", DATASET_RIGIDBODY) + _sized(version, desc)
    return packet(NAT_MODELDEF, struct.pack("<i", len(bodies)) + datasets)


@dataclass(frozen=True)
class StreamedBody:
    """One rigid body in one frame, already in the streamed (vendor) frame."""

    ident: int
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    tracked: bool = True
    mean_error_m: float = 0.0


_RIGID_BODY = struct.Struct("<i3f4ffh")


def frame_packet(
    version: tuple[int, int],
    frame_number: int,
    bodies: Sequence[StreamedBody],
    timestamp_s: float,
    exposure_ticks: int,
    received_ticks: int,
    transmit_ticks: int,
) -> bytes:
    """``NAT_FRAMEOFDATA`` for rigid bodies only, in the layout of ``version``."""
    rbs = b"".join(
        _RIGID_BODY.pack(
            b.ident,
            *b.position,
            *b.quaternion,
            b.mean_error_m,
            RB_TRACKING_VALID if b.tracked else 0,
        )
        for b in bodies
    )
    out = struct.pack("<i", frame_number & 0x7FFFFFFF)
    out += _section(version, 0)  # marker sets
    out += _section(version, 0)  # other (unlabeled) markers
    out += _section(version, len(bodies), rbs)
    out += _section(version, 0)  # skeletons
    if version >= (4, 1):
        out += _section(version, 0)  # assets
    out += _section(version, 0)  # labeled markers
    out += _section(version, 0)  # force plates
    out += _section(version, 0)  # devices
    out += struct.pack("<II", 0, 0)  # timecode, subframe
    out += struct.pack("<d", timestamp_s)
    out += struct.pack("<QQQ", exposure_ticks, received_ticks, transmit_ticks)
    if version >= (4, 1):
        out += struct.pack("<II", 0, 0)  # precision timestamp (PTP): not kept
    out += struct.pack("<h", 0)  # frame params
    out += struct.pack("<i", 0)  # end of data
    return packet(NAT_FRAMEOFDATA, out)
