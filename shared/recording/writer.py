"""Writing Zenoh traffic to MCAP: :class:`FlightRecorder`.

One channel per key (topic = the key), registered with its schema the first time
the key is written to a file part. Messages are the wire payloads unchanged
(message encoding ``json``), in zstd-compressed chunks, with explicit integer
nanosecond times: ``log_time`` is when the recorder received the message,
``publish_time`` is the message's own stamp (``stamp_ns``; ``assigned_at_ns`` for
a formation assignment) when it has a valid one, else ``log_time``. The file
itself is written by :class:`shared.recording.mcap_file.McapFile`.

What each key is (its model, schema, stamp field, whether it derives Foxglove
messages, its channel in the current part) is found once per key and kept
(a route); a payload then costs a dictionary lookup, a read of its stamp
straight from the JSON (no parse) and its record. :meth:`FlightRecorder.write_many`
writes a batch under one lock (the writer thread's way); :meth:`FlightRecorder.write`
writes one.

Crash safety: a chunk is written only once it is complete, so a file cut short
holds every chunk before the cut. A chunk is closed when it outgrows
``chunk_size``, and :meth:`FlightRecorder.flush_if_due` also closes it once
``flush_interval_s`` has passed since the last flush, and flushes the stream.
Once flushed, the chunk is the operating system's and survives the process
being killed, so a crash loses at most the last ``flush_interval_s`` of
messages. A background thread then fsyncs the file, so that a power cut loses
little more, without the writer ever waiting on the disk.

Rotation: with a split size or duration, the recording is a numbered set of
complete MCAP files (``run_000.mcap``, ``run_001.mcap``, ...); each part has its
own header, ``wingman`` metadata, schemas, channels, summary and index.

Sampling: every payload is recorded, but each key's payloads are validated as
their model at most ``sample_rate_hz`` times a second (by their own stamps),
and always when a pose's ``tracked`` flag changes; between samples the stamp is
read straight from the JSON (at 50 drones a recorder sees about 10,000
payloads a second, and validating each was a third of its time). Derived
channels: a validated ``BodyPose`` on the recorder's prefix also gives the
Foxglove messages of :mod:`shared.recording.foxglove` (``/<prefix>/tf``,
``/<prefix>/scene``), written right after the pose into the same part, with the
pose's ``log_time`` and ``publish_time``. Their schemas and channels are
registered lazily per part like every other.

Poses from frames: each ``MocapFrame`` on the recorder's prefix also writes
every body in it on that body's own pose key (``{prefix}/bodies/{id}/pose``),
with the frame's ``log_time`` (:mod:`shared.recording.frame_poses`), so the
recorder need not hear those keys while frames come (``wingman record`` does
not). A pose heard on its own key within ``FRAMED_NS`` of a frame is in the
recording already, from its frame, and is not written again (counted in
``RecorderStats.in_frames``).
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import re
import socket
import threading
import time
import tomllib
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import IO, Literal, TypeGuard

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType
from pydantic import BaseModel, ValidationError

from shared.keys import Keys
from shared.models import BodyPose, MocapFrame
from shared.recording.foxglove import DerivedMessage, derived_messages
from shared.recording.frame_poses import frame_poses
from shared.recording.mcap_file import MESSAGE_RECORD_OVERHEAD, McapFile
from shared.recording.schemas import (
    MESSAGE_ENCODING,
    SchemaRecord,
    model_for_key,
    schema_for_model,
    stamp_field,
)

log = logging.getLogger(__name__)

#: Name of the metadata record every Wingman recording carries.
METADATA_NAME = "wingman"
#: Chunks are closed once their uncompressed records pass this many bytes...
DEFAULT_CHUNK_SIZE = 1024 * 1024
#: ...and at least this often, s.
DEFAULT_FLUSH_INTERVAL_S = 1.0
#: Poses validated (and derived for Foxglove) per key and second, at most.
DEFAULT_SAMPLE_RATE_HZ = 20.0
#: Payloads of every other key validated per key and second, at most: they derive
#: nothing, so a check a second is enough to count a key that does not validate.
CHECK_RATE_HZ = 1.0
#: Bytes a message record adds to its payload inside a chunk (opcode, length,
#: channel, sequence, two times) and in its message index entry.
MESSAGE_OVERHEAD = MESSAGE_RECORD_OVERHEAD + 16
_MAX_U64 = 2**64
#: A pose heard on its own key this soon after a frame (log time) is in the recording
#: already, from the frame, ns; later ones (the frames stopped) are written as heard.
FRAMED_NS = 500_000_000
#: A body id that may name a key (``BodyId``'s pattern).
_BODY_ID = re.compile(r"[A-Za-z0-9_.-]{1,64}")
#: The first ``frame_seq`` of a payload: a pose's, or a frame's own (before its bodies).
_FRAME_SEQ = re.compile(rb'"frame_seq":(\d+)')


def wingman_version() -> str:
    """Wingman's version: the installed distribution's, else the checkout's pyproject."""
    with contextlib.suppress(importlib_metadata.PackageNotFoundError):
        return importlib_metadata.version("wingman")
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        return str(tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]["version"])
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return "unknown"


def part_path(base: str | Path, index: int) -> Path:
    """The ``index``-th part of a split recording: ``runs/a.mcap`` -> ``runs/a_003.mcap``."""
    base = Path(base)
    return base.with_name(f"{base.stem}_{index:03d}{base.suffix or '.mcap'}")


def _not_json_constant(name: str) -> object:
    raise ValueError(f"{name} is not JSON")


def parse_json(payload: bytes) -> object:
    """Strict JSON: NaN and Infinity, which Python's json accepts, are refused."""
    return json.loads(payload, parse_constant=_not_json_constant)


_STAMP_PATTERNS: dict[str, re.Pattern[bytes]] = {}


def _stamp_pattern(name: str) -> re.Pattern[bytes]:
    """``"name":<digits>`` in a JSON payload: a model's own stamp comes before any nested
    one (pydantic writes fields in order), so the first match is the model's."""
    pattern = _STAMP_PATTERNS.get(name)
    if pattern is None:
        pattern = _STAMP_PATTERNS[name] = re.compile(rb'"' + name.encode() + rb'":(\d{1,20})[,}]')
    return pattern


def _valid_time(value: object) -> TypeGuard[int]:
    return type(value) is int and 0 <= value < _MAX_U64


@dataclass
class RecorderStats:
    """What a recorder did, per key."""

    written: Counter[str] = field(default_factory=Counter)
    #: Payloads that were not JSON: not recorded.
    skipped: Counter[str] = field(default_factory=Counter)
    #: Sampled JSON payloads on a known key that did not validate as their model:
    #: recorded as they were, with publish_time = log_time.
    invalid: Counter[str] = field(default_factory=Counter)
    #: Every file part opened, in order.
    parts: list[Path] = field(default_factory=list)
    #: Messages written on derived Foxglove channels, per topic (``/wingman/tf``).
    derived: Counter[str] = field(default_factory=Counter)
    #: Chunks closed early by the flush timer.
    timed_flushes: int = 0
    #: Poses heard on their own key while frames came: written from the frames instead.
    in_frames: int = 0

    def total_written(self) -> int:
        """Messages written across every key and part (derived channels not counted)."""
        return sum(self.written.values())

    def total_skipped(self) -> int:
        """Payloads skipped across every key."""
        return sum(self.skipped.values())


@dataclass(eq=False)
class _Route:
    """What the recorder knows of one key, found the first time the key is written."""

    model: type[BaseModel] | None
    schema: SchemaRecord | None
    #: Reads the model's own stamp from its JSON; None when the model has none.
    stamp: re.Pattern[bytes] | None
    #: The model's stamp field, when it has one.
    stamp_name: str | None
    #: A BodyPose: its tracked flag is sampled on, a valid one derives Foxglove messages.
    pose: bool
    #: A MocapFrame on this prefix: each body in it is written on its own pose key.
    frame: bool
    #: Validate a payload at most once in this long, by stamps, ns (0: every one).
    period_ns: int
    #: The key's channel in the current part; 0 until it is registered there.
    channel: int = 0
    #: Stamp (ns) by which the next sample is due, and the tracked flag of the last
    #: sample; None until a payload of the key has validated.
    due: int | None = None
    tracked: bool | None = None


@dataclass
class _Part:
    """One open MCAP file of a recording."""

    index: int
    path: Path
    file: IO[bytes]
    mcap: McapFile
    #: Schema id by schema name.
    schemas: dict[str, int] = field(default_factory=dict)
    #: Channel id by topic, for the derived topics (keys keep theirs on their route).
    channels: dict[str, int] = field(default_factory=dict)
    first_log_time_ns: int | None = None
    messages: int = 0


class FlightRecorder:
    """Writes payloads of Zenoh keys to an MCAP file (or a numbered set of them).

    Thread-safe: every method takes one lock, so a timer thread may call
    :meth:`flush_if_due` while another thread writes. Files are created
    exclusively: an existing file is never overwritten.

    Args:
        path: the file; with a split size or duration, the base name of the parts.
        keys: the key space, for the models of known keys.
        fleet_text: the fleet file's text, stored in the ``wingman`` metadata.
        metadata: more ``wingman`` metadata (string to string).
        chunk_size: close a chunk once its uncompressed records pass this, bytes.
        flush_interval_s: close the open chunk at least this often, s.
        split_size_bytes: start a new part before one grows past this, bytes.
        split_duration_s: start a new part once one spans this much log time, s.
        fsync: fsync each part after every flush (in a background thread), so
            that a power cut loses little more than a crash.
        compression: of the chunks.
        clock: monotonic seconds, for the flush timer.
        sample_rate_hz: most poses validated per key and second (a validated pose
            also gives its derived Foxglove messages); other keys are validated at
            most ``CHECK_RATE_HZ`` times a second. None validates every payload.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        keys: Keys | None = None,
        fleet_text: str = "",
        metadata: Mapping[str, str] | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        split_size_bytes: int | None = None,
        split_duration_s: float | None = None,
        fsync: bool = True,
        compression: CompressionType = CompressionType.ZSTD,
        clock: Callable[[], float] = time.monotonic,
        sample_rate_hz: float | None = DEFAULT_SAMPLE_RATE_HZ,
    ) -> None:
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s must be positive, got {flush_interval_s}")
        if split_size_bytes is not None and split_size_bytes <= 0:
            raise ValueError(f"split_size_bytes must be positive, got {split_size_bytes}")
        if split_duration_s is not None and not split_duration_s > 0:
            raise ValueError(f"split_duration_s must be positive, got {split_duration_s}")
        if sample_rate_hz is not None and not sample_rate_hz > 0:
            raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
        self.path = Path(path)
        self.keys = keys or Keys()
        self.stats = RecorderStats()
        self._fleet_text = fleet_text
        self._metadata = dict(metadata or {})
        self._chunk_size = chunk_size
        self._flush_interval_s = flush_interval_s
        self._split_size = split_size_bytes
        self._split_duration_ns = (
            None if split_duration_s is None else int(split_duration_s * 1_000_000_000)
        )
        self._syncer: _BackgroundSync | None = None
        self._compression = compression
        self._clock = clock
        self._lock = threading.RLock()
        self._routes: dict[str, _Route] = {}
        self._last_flush = clock()
        self._part: _Part | None = None
        self._closed = False
        #: Log time until which poses heard on their own keys are in the frames, ns.
        self._framed_until_ns = -1
        #: (frame_seq, log time ns) of the last pose written as heard on its key, by key,
        #: while no frame came: its frame, if it comes next, does not write it again.
        self._heard_poses: dict[str, tuple[int, int]] = {}
        self._sample_period_ns = 0 if sample_rate_hz is None else round(1e9 / sample_rate_hz)
        self._check_period_ns = (
            0 if sample_rate_hz is None else max(self._sample_period_ns, round(1e9 / CHECK_RATE_HZ))
        )
        self._open_part(0)
        if fsync:
            self._syncer = _BackgroundSync()

    def poses_in_frames(self, log_time_ns: int) -> bool:
        """Whether a pose heard on its own key at ``log_time_ns`` would be in the recording
        already, from the frames (a frame with bodies came within ``FRAMED_NS``)."""
        with self._lock:
            return log_time_ns < self._framed_until_ns

    @property
    def splitting(self) -> bool:
        """Whether the recording is a numbered set of parts."""
        return self._split_size is not None or self._split_duration_ns is not None

    @property
    def current_path(self) -> Path:
        """The part being written."""
        with self._lock:
            return self.stats.parts[-1]

    def __enter__(self) -> FlightRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- writing ------------------------------------------------------------------

    def write(
        self,
        key: str,
        payload: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> bool:
        """Record one payload received on ``key``; False if it was skipped (not JSON).

        ``publish_time_ns`` defaults to the message's own stamp when it has a
        valid one, else ``log_time_ns``. A valid ``BodyPose`` on this prefix also
        writes its derived Foxglove messages (see the module's docstring).
        """
        if publish_time_ns is not None and not _valid_time(publish_time_ns):
            raise ValueError(
                f"publish_time_ns must be an integer ns in [0, 2^64), got {publish_time_ns}"
            )
        with self._lock:
            written = self._write(key, bytes(payload), log_time_ns, publish_time_ns)
            self.flush_if_due()
            return written

    def write_many(self, items: Iterable[tuple[bytes, str, int]]) -> None:
        """Record ``(payload, key, log_time_ns)`` in turn, as :meth:`write` does, under one
        lock, and check the flush timer once at the end (the writer thread's way)."""
        with self._lock:
            write = self._write
            for payload, key, log_time_ns in items:
                write(key, payload, log_time_ns, None)
            self.flush_if_due()

    def _write(
        self,
        key: str,
        payload: bytes,
        log_time_ns: int,
        publish_time_ns: int | None,
        from_frame: bool = False,
    ) -> bool:
        if type(log_time_ns) is not int or not 0 <= log_time_ns < _MAX_U64:
            raise ValueError(f"log_time_ns must be an integer ns in [0, 2^64), got {log_time_ns}")
        if self._closed:
            raise RuntimeError("the recorder is closed")
        route = self._routes.get(key) or self._route(key)
        if route.pose and not from_frame:
            if log_time_ns < self._framed_until_ns:
                self.stats.in_frames += 1
                return True
            # Frames may start any time: a pose heard just before its own frame (Zenoh
            # orders samples per key, not across keys) is not written again from it.
            found = _FRAME_SEQ.search(payload)
            if found is not None:
                self._heard_poses[key] = (int(found.group(1)), log_time_ns)
        # The stamp straight from the JSON: digits, so an int >= 0 (None if out of range).
        stamp: int | None = None
        sampled = True
        if route.model is not None and payload[:1] == b"{" and payload[-1:] == b"}":
            found = route.stamp.search(payload) if route.stamp is not None else None
            if found is not None and (stamp := int(found.group(1))) >= _MAX_U64:
                stamp = None
            due = route.due
            if due is not None and stamp is not None:
                tracked = (b'"tracked":true' in payload) if route.pose else None
                # Validated unless the key's last valid sample is recent: its due stamp
                # within one period after this one's, less a tenth for jitter, and of the
                # same tracking. A stamp out of order, or none, is validated.
                period = route.period_ns
                sampled = tracked != route.tracked or not (
                    due - period <= stamp < due - period // 10
                )
        message: BaseModel | None = None
        if sampled:
            parsed = self._parse(key, route, payload)
            if parsed is False:
                self.stats.skipped[key] += 1
                return False
            value, message = parsed
            stamp = value if _valid_time(value) else None
            if message is not None and stamp is not None:
                self._note_sample(route, message, stamp)
        if publish_time_ns is None:
            publish_time_ns = log_time_ns if stamp is None else stamp
        derived: list[DerivedMessage] = []
        if route.pose and isinstance(message, BodyPose):
            derived = derived_messages(message, self.keys.prefix)
        if self._split_size is not None or self._split_duration_ns is not None:
            size = len(payload) + sum(len(d.data) + MESSAGE_OVERHEAD for d in derived)
            self._rotate_if_due(log_time_ns, size)
        part = self._current()
        if not route.channel:
            route.channel = self._channel(part, key, route.schema)
        if part.first_log_time_ns is None:
            part.first_log_time_ns = log_time_ns
        part.mcap.add_message(route.channel, log_time_ns, publish_time_ns, payload)
        part.messages += 1
        self.stats.written[key] += 1
        for extra in derived:
            channel = part.channels.get(extra.topic)
            if channel is None:
                channel = self._channel(part, extra.topic, extra.schema)
            part.mcap.add_message(channel, log_time_ns, publish_time_ns, extra.data)
            part.messages += 1
            self.stats.derived[extra.topic] += 1
        if route.frame:
            self._write_frame_poses(payload, log_time_ns)
        return True

    def _write_frame_poses(self, frame: bytes, log_time_ns: int) -> None:
        """Each body of a MocapFrame payload on its own pose key, at the frame's log time,
        but a pose of this same frame already written as heard on its key."""
        heard = self._heard_poses
        found = _FRAME_SEQ.search(frame) if heard else None
        seq = int(found.group(1)) if found is not None else None
        for body, pose in frame_poses(frame):
            if not _BODY_ID.fullmatch(body):
                continue
            self._framed_until_ns = log_time_ns + FRAMED_NS
            key = self.keys.body_pose(body)
            before = heard.pop(key, None) if heard else None
            if before is not None and before[0] == seq and 0 <= log_time_ns - before[1] < FRAMED_NS:
                self.stats.in_frames += 1
                continue
            self._write(key, pose, log_time_ns, None, True)
        if self._framed_until_ns > log_time_ns:
            heard.clear()  # frames come: no pose is heard on its key any more

    def _route(self, key: str) -> _Route:
        model = model_for_key(key, self.keys)
        name = stamp_field(model) if model is not None else None
        pose = model is BodyPose
        route = _Route(
            model=model,
            schema=schema_for_model(model) if model is not None else None,
            stamp=_stamp_pattern(name) if name is not None else None,
            stamp_name=name,
            pose=pose,
            frame=model is MocapFrame,
            period_ns=self._sample_period_ns if pose else self._check_period_ns,
        )
        self._routes[key] = route
        return route

    def _note_sample(self, route: _Route, message: BaseModel, stamp: int) -> None:
        """A payload validated: the key's next sample is due one period on. Deadlines
        advance by one period, so 120 Hz poses sampled at 20 Hz give 20, not 17."""
        tracked = message.tracked if isinstance(message, BodyPose) else None
        period = route.period_ns
        due = stamp + period
        if route.due is not None and route.tracked == tracked and 0 <= stamp - route.due < period:
            due = route.due + period
        route.due, route.tracked = due, tracked

    def _parse(
        self, key: str, route: _Route, payload: bytes
    ) -> tuple[object, BaseModel | None] | Literal[False]:
        """(the payload's own stamp or None, its model if it validates); False if not JSON."""
        model = route.model
        if model is not None:
            try:
                message = model.model_validate_json(payload)
            except ValidationError:
                pass
            else:
                name = route.stamp_name
                return (getattr(message, name) if name else None), message
        try:
            value = parse_json(payload)
        except ValueError:  # includes UnicodeDecodeError
            return False
        if model is not None:
            self.stats.invalid[key] += 1
            if self.stats.invalid[key] == 1:
                log.warning("recording a payload on %s that is not a %s", key, model.__name__)
            return None, None
        return (value.get("stamp_ns") if isinstance(value, dict) else None), None

    def _channel(self, part: _Part, topic: str, schema: SchemaRecord | None) -> int:
        """Register ``topic``'s channel (and its schema, if new to the part) in ``part``."""
        schema_id = 0
        if schema is not None:
            schema_id = part.schemas.get(schema.name, 0)
            if not schema_id:
                schema_id = part.mcap.add_schema(schema.name, schema.encoding, schema.data)
                part.schemas[schema.name] = schema_id
        channel_id = part.mcap.add_channel(topic, MESSAGE_ENCODING, schema_id)
        part.channels[topic] = channel_id
        return channel_id

    # -- flushing -----------------------------------------------------------------

    def seconds_until_flush(self) -> float:
        """How long until the flush timer is due, s (0 if it is)."""
        with self._lock:
            return max(0.0, self._last_flush + self._flush_interval_s - self._clock())

    def flush_if_due(self) -> bool:
        """Close the open chunk if ``flush_interval_s`` has passed since the last flush."""
        with self._lock:
            if self._closed or self._clock() - self._last_flush < self._flush_interval_s:
                return False
            had_data = self._current().mcap.pending
            self.flush()
            if had_data:
                self.stats.timed_flushes += 1
            return had_data

    def flush(self) -> None:
        """Close the open chunk, write it and its indexes out; fsync in the background."""
        with self._lock:
            self._last_flush = self._clock()
            if self._closed:
                return
            part = self._current()
            if not part.mcap.pending:
                return
            part.mcap.flush()  # the chunk, its indexes, and the stream's own flush
            if self._syncer is not None:
                self._syncer.request(part.file.fileno())

    # -- parts --------------------------------------------------------------------

    def size_estimate(self) -> int:
        """Bytes of the current part so far, counting the open chunk uncompressed."""
        with self._lock:
            return self._current().mcap.size

    def _rotate_if_due(self, log_time_ns: int, payload_size: int) -> None:
        part = self._current()
        if part.messages == 0:
            return
        too_big = (
            self._split_size is not None
            and part.mcap.size + payload_size + MESSAGE_OVERHEAD > self._split_size
        )
        too_long = (
            self._split_duration_ns is not None
            and part.first_log_time_ns is not None
            and log_time_ns - part.first_log_time_ns >= self._split_duration_ns
        )
        if too_big or too_long:
            self._close_part()
            self._open_part(part.index + 1)

    def _open_part(self, index: int) -> None:
        path = part_path(self.path, index) if self.splitting else self.path
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except FileExistsError:  # a file where the directory should be
            raise NotADirectoryError(errno.ENOTDIR, "not a directory", str(path.parent)) from None
        stream = open(path, "xb")  # noqa: SIM115 - owned by the part, closed in _close_part
        try:
            mcap = McapFile(
                stream,
                compression=self._compression,
                chunk_size=self._chunk_size,
                library=f"wingman/{wingman_version()} {LIBRARY_IDENTIFIER}",
            )
            mcap.add_metadata(METADATA_NAME, self._metadata_record(index))
            stream.flush()
        except BaseException:
            stream.close()
            raise
        self._part = _Part(index=index, path=path, file=stream, mcap=mcap)
        for route in self._routes.values():
            route.channel = 0  # registered again in this part, as each key comes
        self.stats.parts.append(path)
        log.info("recording to %s", path)

    def _metadata_record(self, index: int) -> dict[str, str]:
        record = {
            "wingman_version": wingman_version(),
            "prefix": self.keys.prefix,
            "fleet": self._fleet_text,
            "host": socket.gethostname(),
            "created_ns": str(time.time_ns()),
            "part": str(index),
        }
        record.update(self._metadata)
        return record

    def _close_part(self) -> None:
        part, self._part = self._part, None
        if part is None:
            return
        try:
            part.mcap.finish()
            if self._syncer is not None:
                self._syncer.request(part.file.fileno())
        finally:
            part.file.close()
        log.info("closed %s: %d messages", part.path, part.messages)

    def _current(self) -> _Part:
        if self._part is None:
            raise RuntimeError("the recorder has no open file")
        return self._part

    def close(self) -> None:
        """Write the summary and index of the current part and close it (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._close_part()
            finally:
                if self._syncer is not None:
                    self._syncer.stop()


class _BackgroundSync:
    """fsyncs files in a thread of its own, so that the writer never waits on the disk.

    Each request fsyncs a duplicate of the file descriptor, so a part may be
    closed (and the next one opened) while its last sync is still running.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._pending: list[int] = []
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="record-fsync", daemon=True)
        self._thread.start()

    def request(self, fileno: int) -> None:
        """fsync the file open as ``fileno`` soon."""
        fd = os.dup(fileno)
        with self._cond:
            self._pending.append(fd)
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._pending and not self._stopping:
                    self._cond.wait()
                fds, self._pending = self._pending, []
                stopping = self._stopping
            for fd in fds:
                try:
                    os.fsync(fd)
                except OSError as err:
                    log.warning("fsync failed: %s", err)
                finally:
                    os.close(fd)
            if stopping and not fds:
                return

    def stop(self) -> None:
        """Finish the requests made so far, then end the thread."""
        with self._cond:
            self._stopping = True
            self._cond.notify()
        self._thread.join()
