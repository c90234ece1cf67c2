"""The bodies of a ``MocapFrame`` payload as each body's own ``BodyPose`` payload.

Mocap ingestion publishes every body of a frame twice: inside the frame on
``{prefix}/mocap/frame`` and on the body's own ``{prefix}/bodies/{id}/pose``.
The recorder records the per-body pose keys from the frame instead of hearing
them (at 50 drones and 120 Hz, 6,120 samples a second that the router and the
recorder each handled, and that the mocap no longer sends when nobody else
listens: Zenoh drops a put with no matching subscriber at the publisher).

Ingestion writes a frame's bodies as exactly the bytes of each body's pose
(``services/mocap/frames.py``), so the frame is cut at the start of each body,
without parsing; a frame in another layout (another publisher's JSON) is
parsed and each body written back as compact JSON.
"""

from __future__ import annotations

import json

#: How every BodyPose that mocap ingestion writes begins.
POSE_HEAD = b'{"v":1,"body":"'
_BODIES = b',"bodies":['
_SPLIT = b"," + POSE_HEAD


def frame_poses(payload: bytes) -> list[tuple[str, bytes]]:
    """``(body id, BodyPose JSON)`` for each body in a MocapFrame payload, in order.

    Empty for a frame with no bodies, and for a payload that is not a frame's
    JSON (it is recorded as it came; nothing is derived from it). The pieces
    are not validated here: the recorder validates them as it does any pose.
    """
    start = payload.find(_BODIES)
    if start >= 0 and payload.endswith(b"]}"):
        inner = payload[start + len(_BODIES) : -2]
        if not inner:
            return []
        if inner.startswith(POSE_HEAD):
            pieces = inner.split(_SPLIT)
            out: list[tuple[str, bytes]] = []
            for i, piece in enumerate(pieces):
                pose = piece if i == 0 else POSE_HEAD + piece
                end = pose.find(b'"', len(POSE_HEAD))
                if end < 0 or not pose.endswith(b"}"):
                    return _parsed(payload)
                out.append((pose[len(POSE_HEAD) : end].decode("utf-8", "replace"), pose))
            return out
    return _parsed(payload)


def _parsed(payload: bytes) -> list[tuple[str, bytes]]:
    """The slow way, for a frame in another layout: parse, then each body as compact JSON."""
    try:
        frame = json.loads(payload)
    except ValueError:  # includes UnicodeDecodeError
        return []
    bodies = frame.get("bodies") if isinstance(frame, dict) else None
    if not isinstance(bodies, list):
        return []
    out: list[tuple[str, bytes]] = []
    for body in bodies:
        if isinstance(body, dict) and isinstance(body.get("body"), str):
            out.append((body["body"], json.dumps(body, separators=(",", ":")).encode()))
    return out
