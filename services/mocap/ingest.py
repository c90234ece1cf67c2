"""From raw frames to published poses: names to ids, axes, gate, segments, counters.

:class:`Ingestor` does no I/O of its own: it calls the ``publish_pose`` and
``publish_frame`` functions it is given, so the service, the tests and the
benchmark drive the same code.
"""

from __future__ import annotations

import logging
import math
import statistics
import threading
from collections import deque
from collections.abc import Callable, Mapping, Sequence

from services.mocap.frames import (
    BodySpec,
    encode_body_poses,
    encode_mocap_frame,
    vendor_to_world,
)
from services.mocap.gate import Gate, Verdict
from shared.fleet import UpAxis
from shared.models.mocap import MocapStatus

log = logging.getLogger("wingman.mocap")

#: Frame intervals kept for the rate and jitter figures.
WINDOW = 240
_NAN3 = (math.nan, math.nan, math.nan)
_UNIT_Q = (0.0, 0.0, 0.0, 1.0)
#: publish_pose(body id, BodyPose JSON) and publish_frame(MocapFrame JSON).
PublishPose = Callable[[str, bytes], None]
PublishFrame = Callable[[bytes], None]


class Ingestor:
    """Turns each :class:`~services.mocap.sources.RawFrame`'s bodies into published poses.

    Thread-safe: :meth:`ingest` runs on the source's thread, :meth:`tick` and
    :meth:`status` on a watchdog's.
    """

    def __init__(
        self,
        specs: Sequence[BodySpec],
        gate: Gate,
        *,
        source: str,
        up_axis: UpAxis,
        rate_hz: float,
        publish_pose: PublishPose,
        publish_frame: PublishFrame,
    ) -> None:
        self.specs = list(specs)
        #: Rigid-body name (or body id) -> index in ``specs``.
        self._slots: dict[str, int] = {}
        for i, spec in enumerate(self.specs):
            self._slots[spec.id] = i
        for i, spec in enumerate(self.specs):  # a rigid-body name wins over an id
            self._slots[spec.mocap_name] = i
        self.gate = gate
        self.source = source
        self.up_axis = up_axis
        self.rate_hz = rate_hz
        self._publish_pose = publish_pose
        self._publish_frame = publish_frame
        self._lock = threading.Lock()
        self.frames = 0
        self.dropped_frames = 0
        #: Frames counted missed since the last normal interval: a bunch that follows
        #: gives them back (see ``_count``).
        self._late = 0
        self.unknown: set[str] = set()
        self._last_recv_ns: int | None = None
        self._intervals: deque[float] = deque(maxlen=WINDOW)
        #: Each body's formation-marker span in the source's rigid-body models, m
        #: (``services/mocap/markers.py``), set once the source is open.
        self.marker_spans_m: dict[str, float] = {}

    def ingest(self, bodies: Mapping[str, tuple[object, object]], recv_ns: int) -> bytes:
        """Gate and publish one frame received at ``recv_ns``; returns the MocapFrame JSON.

        The MocapFrame is put first, then each body's BodyPose: controllers react
        to the frame, so it should not wait behind a put per body.
        """
        with self._lock:
            self._count(recv_ns)
            seq = self.frames
            # Each reading in the slot of its spec (so the specs' loop needs no lookup).
            readings: list[tuple[object, object] | None] = [None] * len(self.specs)
            slots = self._slots
            for name, pose in bodies.items():
                slot = slots.get(name)
                if slot is None:
                    if name not in self.unknown:
                        self.unknown.add(name)
                        log.warning("rigid body %r is not in the fleet file; ignored", name)
                    continue
                readings[slot] = pose
            observe = self.gate.observe
            up_axis = self.up_axis
            judged: list[tuple[BodySpec, Verdict]] = []
            for spec, raw in zip(self.specs, readings, strict=True):
                if raw is None:
                    verdict = observe(spec.id, None, None, recv_ns)
                else:
                    try:
                        p, q = vendor_to_world(raw[0], raw[1], up_axis)  # type: ignore[arg-type]  # may raise
                    except (TypeError, ValueError):
                        # A malformed reading becomes NaN, which the gate drops and counts.
                        p, q = _NAN3, _UNIT_Q
                    verdict = observe(spec.id, p, q, recv_ns)
                if verdict is not None:
                    judged.append((spec, verdict))
            poses = encode_body_poses(judged, seq, recv_ns)
            frame = encode_mocap_frame(seq, recv_ns, self.source, poses)
            self._publish_frame(frame)
            for (spec, _), payload in zip(judged, poses, strict=True):
                self._publish_pose(spec.id, payload)
            return frame

    def _count(self, recv_ns: int) -> None:
        """Count a frame, and the frames a gap before it says were missed.

        A gap of k periods counts k - 1 frames missed. Frames that then come less
        than half a period apart were late, not lost (a bunch: the source, or the
        host, stalled and caught up): each gives one of those back, until a frame
        comes at the normal interval. Counted from gaps alone, a loaded host with
        every frame arriving showed hundreds "dropped" a minute.
        """
        self.frames += 1
        if self._last_recv_ns is not None:
            gap = (recv_ns - self._last_recv_ns) / 1e9
            self._intervals.append(gap)
            periods = gap * self.rate_hz
            missed = round(periods) - 1
            if missed > 0:
                self.dropped_frames += missed
                self._late += missed
            elif periods < 0.5 and self._late > 0:
                self.dropped_frames -= 1
                self._late -= 1
            else:
                self._late = 0
        self._last_recv_ns = recv_ns

    def tick(self, now_ns: int) -> list[bytes]:
        """Publish, as stale, the bodies no frame has mentioned lately (the stream stopped)."""
        with self._lock:
            specs = {s.id: s for s in self.specs}
            judged = [(specs[v.body], v) for v in self.gate.expire(now_ns)]
            payloads = encode_body_poses(judged, self.frames, now_ns)
        for (spec, _), payload in zip(judged, payloads, strict=True):
            self._publish_pose(spec.id, payload)
        return payloads

    def status(self, now_ns: int) -> MocapStatus:
        """The counters now."""
        with self._lock:
            intervals = list(self._intervals)
            stale_ns = self.gate.config.stale_after_ns
            connected = self._last_recv_ns is not None and now_ns - self._last_recv_ns <= stale_ns
            tracked = [s.id for s in self.specs if self.gate.quality(s.id) == "ok" and connected]
            # Rate and jitter over the intervals of the last second or so.
            recent: list[float] = []
            total = 0.0
            for gap in reversed(intervals):
                recent.append(gap)
                total += gap
                if total >= 1.0:
                    break
            rate = len(recent) / total if total > 0 and connected else 0.0
            jitter = statistics.pstdev(recent) * 1e3 if len(recent) >= 2 else 0.0
            return MocapStatus(
                stamp_ns=now_ns,
                source=self.source,
                connected=connected,
                frames=self.frames,
                rate_hz=rate,
                jitter_ms=jitter,
                dropped_frames=self.dropped_frames,
                nonfinite=self.gate.nonfinite,
                jumps=self.gate.jumps,
                tracked=tracked,
                untracked=[s.id for s in self.specs if s.id not in tracked],
                unknown=sorted(self.unknown),
                marker_spans_m=dict(self.marker_spans_m),
            )
