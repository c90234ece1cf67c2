"""Writing Zenoh traffic to MCAP: :class:`FlightRecorder`.

One channel per key (topic = the key), registered with its schema the first time
the key is written to a file part. Messages are the wire payloads unchanged
(message encoding ``json``), in zstd-compressed chunks, with explicit integer
nanosecond times: ``log_time`` is when the recorder received the message,
``publish_time`` is the message's own stamp (``stamp_ns``; ``assigned_at_ns`` for
a formation assignment) when it has a valid one, else ``log_time``.

Crash safety: a chunk is written only once it is complete, so a file cut short
holds every chunk before the cut. The mcap Writer closes a chunk by itself only
when it outgrows ``chunk_size``; :meth:`FlightRecorder.flush_if_due` also closes
it once ``flush_interval_s`` has passed since the last flush, through the Writer's
public ``flush()`` (it finishes the open chunk and its message indexes, writes
them out and flushes the stream; mcap 1.5 and later). Once flushed, the chunk is the
operating system's and survives the process being killed, so a crash loses at
most the last ``flush_interval_s`` of messages. A background thread then fsyncs
the file, so that a power cut loses little more, without the writer ever waiting
on the disk.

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
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import IO, Literal, TypeGuard

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer
from pydantic import BaseModel, ValidationError

from shared.keys import Keys
from shared.models import BodyPose
from shared.recording.foxglove import DerivedMessage, derived_messages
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
#: Payloads validated (and poses derived for Foxglove) per key and second, at most.
DEFAULT_SAMPLE_RATE_HZ = 20.0
#: Bytes a message record adds to its payload inside a chunk (opcode, length,
#: channel, sequence, two times) and in its message index entry.
MESSAGE_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8 + 16
_MAX_U64 = 2**64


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


def _stamp_in(payload: bytes, name: str | None) -> int | None:
    """The first ``"name":<digits>`` of a JSON payload, read without parsing it (a
    model's own stamp comes before any nested one: pydantic writes fields in order)."""
    if name is None:
        return None
    pattern = _STAMP_PATTERNS.get(name)
    if pattern is None:
        pattern = _STAMP_PATTERNS[name] = re.compile(rb'"' + name.encode() + rb'":(\d{1,20})[,}]')
    found = pattern.search(payload)
    return int(found.group(1)) if found else None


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

    def total_written(self) -> int:
        """Messages written across every key and part (derived channels not counted)."""
        return sum(self.written.values())

    def total_skipped(self) -> int:
        """Payloads skipped across every key."""
        return sum(self.skipped.values())


@dataclass
class _Part:
    """One open MCAP file of a recording."""

    index: int
    path: Path
    file: IO[bytes]
    writer: Writer
    #: Schema id by schema name.
    schemas: dict[str, int] = field(default_factory=dict)
    channels: dict[str, int] = field(default_factory=dict)
    sequences: Counter[int] = field(default_factory=Counter)
    first_log_time_ns: int | None = None
    messages: int = 0
    #: Bytes added to the chunk in progress, uncompressed.
    pending: int = 0
    #: The stream position after the last chunk the Writer wrote out.
    written_to: int = 0
    #: Whether anything went into the Writer since the last flush.
    dirty: bool = False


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
        sample_rate_hz: most payloads validated per key and second (a validated
            pose also gives its derived Foxglove messages); None validates every one.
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
        self._models: dict[str, type[BaseModel] | None] = {}
        self._stamp_names: dict[type[BaseModel], str | None] = {}
        self._last_flush = clock()
        self._part: _Part | None = None
        self._closed = False
        if sample_rate_hz is not None and not sample_rate_hz > 0:
            raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
        self._sample_period_ns = 0 if sample_rate_hz is None else round(1e9 / sample_rate_hz)
        #: per key: (stamp_ns the next sample is due, tracked flag of the last sample)
        self._sample_due: dict[str, tuple[int, bool | None]] = {}
        self._open_part(0)
        if fsync:
            self._syncer = _BackgroundSync()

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
        if not _valid_time(log_time_ns):
            raise ValueError(f"log_time_ns must be an integer ns in [0, 2^64), got {log_time_ns}")
        if publish_time_ns is not None and not _valid_time(publish_time_ns):
            raise ValueError(
                f"publish_time_ns must be an integer ns in [0, 2^64), got {publish_time_ns}"
            )
        payload = bytes(payload)
        with self._lock:
            if self._closed:
                raise RuntimeError("the recorder is closed")
            model = self._model_for(key)
            stamp: object = None
            message: BaseModel | None = None
            sampled = True
            if model is not None and payload[:1] == b"{" and payload[-1:] == b"}":
                stamp = _stamp_in(payload, self._stamp_name(model))
                tracked = (b'"tracked":true' in payload) if model is BodyPose else None
                sampled = self._sample_now(key, stamp, tracked)
            if sampled:
                parsed = self._parse(key, model, payload)
                if parsed is False:
                    self.stats.skipped[key] += 1
                    return False
                stamp, message = parsed
                if message is not None:
                    self._note_sample(key, message, stamp)
            if publish_time_ns is None:
                publish_time_ns = stamp if _valid_time(stamp) else log_time_ns
            derived: list[DerivedMessage] = []
            if isinstance(message, BodyPose):
                derived = derived_messages(message, self.keys.prefix)
            size = len(payload) + sum(len(d.data) + MESSAGE_OVERHEAD for d in derived)
            self._rotate_if_due(log_time_ns, size)
            part = self._current()
            schema = schema_for_model(model) if model is not None else None
            self._add(part, key, schema, payload, log_time_ns, publish_time_ns)
            self.stats.written[key] += 1
            for extra in derived:
                self._add(part, extra.topic, extra.schema, extra.data, log_time_ns, publish_time_ns)
                self.stats.derived[extra.topic] += 1
            self.flush_if_due()
            return True

    def _sample_now(self, key: str, stamp: object, tracked: bool | None) -> bool:
        """Whether this payload is validated: yes unless the key's last valid sample is
        recent (its stamp within one period before this one's, less a tenth for jitter)
        and of the same tracking. Deadlines advance by one period, so 120 Hz poses
        sampled at 20 Hz give 20, not 17; a stamp out of order, or none, is sampled."""
        last = self._sample_due.get(key)
        if self._sample_period_ns == 0 or last is None or last[1] != tracked:
            return True
        if not _valid_time(stamp):
            return True
        period = self._sample_period_ns
        return not (last[0] - period <= stamp < last[0] - period // 10)

    def _note_sample(self, key: str, message: BaseModel, stamp: object) -> None:
        """A payload validated: the key's next sample is due one period on."""
        if not _valid_time(stamp):
            return
        tracked = message.tracked if isinstance(message, BodyPose) else None
        last = self._sample_due.get(key)
        period = self._sample_period_ns
        due = stamp + period
        if last is not None and last[1] == tracked and 0 <= stamp - last[0] < period:
            due = last[0] + period
        self._sample_due[key] = (due, tracked)

    def _stamp_name(self, model: type[BaseModel]) -> str | None:
        name = self._stamp_names.get(model, "")
        if name == "":
            name = self._stamp_names[model] = stamp_field(model)
        return name

    def _add(
        self,
        part: _Part,
        topic: str,
        schema: SchemaRecord | None,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int,
    ) -> None:
        """One message on ``topic``'s channel (registered first if new to the part), ns."""
        channel_id = self._channel(part, topic, schema)
        part.writer.add_message(
            channel_id=channel_id,
            log_time=log_time_ns,
            data=data,
            publish_time=publish_time_ns,
            sequence=part.sequences[channel_id] % 2**32,
        )
        part.sequences[channel_id] += 1
        part.messages += 1
        part.dirty = True
        if part.first_log_time_ns is None:
            part.first_log_time_ns = log_time_ns
        self._account(part, len(data) + MESSAGE_OVERHEAD)

    def _model_for(self, key: str) -> type[BaseModel] | None:
        if key not in self._models:
            self._models[key] = model_for_key(key, self.keys)
        return self._models[key]

    def _parse(
        self, key: str, model: type[BaseModel] | None, payload: bytes
    ) -> tuple[object, BaseModel | None] | Literal[False]:
        """(the payload's own stamp or None, its model if it validates); False if not JSON."""
        if model is not None:
            try:
                message = model.model_validate_json(payload)
            except ValidationError:
                pass
            else:
                name = stamp_field(model)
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
        channel_id = part.channels.get(topic)
        if channel_id is not None:
            return channel_id
        schema_id = 0
        if schema is not None:
            schema_id = part.schemas.get(schema.name, 0)
            if not schema_id:
                schema_id = part.writer.register_schema(
                    name=schema.name, encoding=schema.encoding, data=schema.data
                )
                part.schemas[schema.name] = schema_id
                self._account(part, len(schema.data) + 64)
        channel_id = part.writer.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id
        )
        part.channels[topic] = channel_id
        self._account(part, len(topic) + 64)
        return channel_id

    def _account(self, part: _Part, added: int) -> None:
        """Keep track of the bytes in the open chunk. The Writer closes a chunk only once
        it outgrows ``chunk_size``, so only then can the stream have moved."""
        part.pending += added
        if part.pending >= self._chunk_size:
            position = part.file.tell()
            if position != part.written_to:
                part.written_to = position
                part.pending = 0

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
            part = self._current()
            had_data = part.dirty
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
            if not part.dirty:
                return
            part.writer.flush()  # the chunk, its indexes, and the stream's own flush
            if self._syncer is not None:
                self._syncer.request(part.file.fileno())
            part.written_to = part.file.tell()
            part.pending = 0
            part.dirty = False

    # -- parts --------------------------------------------------------------------

    def size_estimate(self) -> int:
        """Bytes of the current part so far, counting the open chunk uncompressed."""
        with self._lock:
            part = self._current()
            return part.file.tell() + part.pending

    def _rotate_if_due(self, log_time_ns: int, payload_size: int) -> None:
        part = self._current()
        if not self.splitting or part.messages == 0:
            return
        too_big = (
            self._split_size is not None
            and self.size_estimate() + payload_size + MESSAGE_OVERHEAD > self._split_size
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
            writer = Writer(stream, chunk_size=self._chunk_size, compression=self._compression)
            writer.start(profile="", library=f"wingman/{wingman_version()} {LIBRARY_IDENTIFIER}")
            writer.add_metadata(METADATA_NAME, self._metadata_record(index))
            stream.flush()
        except BaseException:
            stream.close()
            raise
        self._part = _Part(
            index=index, path=path, file=stream, writer=writer, written_to=stream.tell()
        )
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
            part.writer.finish()
            part.file.flush()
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
