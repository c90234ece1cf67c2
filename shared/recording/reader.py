"""Reading recordings back: ``(key, log_time_ns, publish_time_ns, message)``.

A complete file is read through mcap's own reader and its index, in log-time
order. A file a crash left behind has no summary and ends part-way through a
record; :class:`Recording` then reads it sequentially, record by record, up to
the end of the last complete record, and checks each chunk's CRC. Every message
of a complete chunk is returned; the cut-off chunk is not. Such a file is read
in the order it was written, which for ``wingman record`` is arrival order.

Derived Foxglove channels (``/wingman/tf``, ``/wingman/scene``;
:mod:`shared.recording.foxglove`) are not keys: no key filter matches them, so
:func:`read_messages` and :func:`recorded_keys` leave them out unless asked
(``derived=True``), and the replay never republishes them.
:meth:`Recording.channels` lists them, as it lists everything the file holds.
"""

from __future__ import annotations

import io
import logging
import struct
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import zenoh
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import McapReader, make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from pydantic import BaseModel, ValidationError

from shared.recording.foxglove import is_derived_topic
from shared.recording.schemas import model_for_schema_name
from shared.recording.writer import METADATA_NAME, parse_json, part_path

log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")
_KNOWN_OPCODES = frozenset(int(op) for op in Opcode)
#: A footer's body: summary start, summary offset start, summary CRC.
_FOOTER_LENGTH = 8 + 8 + 4


@dataclass(frozen=True)
class RecordedMessage:
    """One recorded message.

    ``message`` is the decoded model when the channel has a Wingman schema and the
    payload validates, else the parsed JSON (or None when ``decode`` was off).
    ``data`` is always the payload exactly as it was on the wire.
    """

    key: str
    log_time_ns: int
    publish_time_ns: int
    message: Any
    data: bytes
    schema_name: str = ""

    @property
    def is_model(self) -> bool:
        """Whether ``message`` is a validated model."""
        return isinstance(self.message, BaseModel)


class KeyFilter:
    """Zenoh key-expression matching of topics, cached per topic.

    With no patterns every recorded key matches; a derived topic (not a Zenoh
    key) never does.
    """

    def __init__(self, patterns: Iterable[str] | None) -> None:
        self.patterns = None if patterns is None else [zenoh.KeyExpr(p) for p in patterns]
        self._cache: dict[str, bool] = {}

    def __call__(self, key: str) -> bool:
        if self.patterns is None:
            return not is_derived_topic(key)
        hit = self._cache.get(key)
        if hit is None:
            try:
                expr = zenoh.KeyExpr(key)
            except zenoh.ZError:
                hit = False
            else:
                hit = any(p.intersects(expr) for p in self.patterns)
            self._cache[key] = hit
        return hit


class _Bounded(io.RawIOBase):
    """The first ``limit`` bytes of a file, so that a reader stops cleanly there."""

    def __init__(self, stream: IO[bytes], limit: int) -> None:
        self._stream = stream
        self._left = limit
        stream.seek(0)

    def readable(self) -> bool:
        return True

    def read(self, size: int = -1) -> bytes:
        if size < 0 or size > self._left:
            size = self._left
        data = self._stream.read(size)
        self._left -= len(data)
        return data

    def readinto(self, buffer: Any) -> int:
        data = self.read(len(buffer))
        buffer[: len(data)] = data
        return len(data)


def complete_length(stream: IO[bytes]) -> tuple[int, bool]:
    """(bytes up to the end of the last complete record, whether the file is whole).

    Walks the records' headers from the start without reading their bodies. A
    record whose length runs past the end of the file, or an opcode that is not
    MCAP's (zeros a crash left behind), ends the walk.
    """
    stream.seek(0, io.SEEK_END)
    size = stream.tell()
    stream.seek(0)
    start = stream.read(len(MAGIC))
    if start != MAGIC:
        if MAGIC.startswith(start):  # created, and cut before its first record
            return 0, False
        raise McapError("not an MCAP file (bad magic)")
    # A whole file ends with a footer record (opcode, length 20, three fields) and
    # the magic again; then there is nothing to walk.
    footer_at = size - len(MAGIC) - _RECORD_HEADER.size - _FOOTER_LENGTH
    if footer_at >= len(MAGIC):
        stream.seek(footer_at)
        tail = stream.read(_RECORD_HEADER.size + _FOOTER_LENGTH + len(MAGIC))
        if tail.endswith(MAGIC) and _RECORD_HEADER.unpack_from(tail) == (
            Opcode.FOOTER,
            _FOOTER_LENGTH,
        ):
            return size, True
    position = len(MAGIC)
    while position + _RECORD_HEADER.size <= size:
        stream.seek(position)
        opcode, length = _RECORD_HEADER.unpack(stream.read(_RECORD_HEADER.size))
        end = position + _RECORD_HEADER.size + length
        if opcode not in _KNOWN_OPCODES or end > size:
            break
        position = end
        if opcode == Opcode.FOOTER:
            stream.seek(position)
            return position, stream.read(len(MAGIC)) == MAGIC
    return position, False


class Recording:
    """One MCAP file of a recording, complete or cut short by a crash.

    Use it as a context manager, or call :meth:`close`.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._stream: IO[bytes] = open(self.path, "rb")  # noqa: SIM115 - closed in close()
        try:
            self.length, self.complete = complete_length(self._stream)
        except BaseException:
            self._stream.close()
            raise
        self.truncated_bytes = self._file_size() - self.length if not self.complete else 0

    def _file_size(self) -> int:
        self._stream.seek(0, io.SEEK_END)
        return self._stream.tell()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file."""
        self._stream.close()

    # -- records ------------------------------------------------------------------

    def _indexed(self) -> McapReader:
        """mcap's own reader, for a complete file (it uses the summary and index)."""
        self._stream.seek(0)
        return make_reader(self._stream, validate_crcs=True)

    def _sequential_records(self) -> Iterator[object]:
        """Every record up to the end of the last complete one, chunks opened."""
        if self.length == 0:
            return
        reader = StreamReader(_Bounded(self._stream, self.length), validate_crcs=True)
        records = reader.records
        while True:
            try:
                record = next(records)
            except (StopIteration, EndOfFile):
                return
            except (McapError, ValueError, struct.error) as err:
                log.warning("%s: stopped at a damaged record: %s", self.path, err)
                return
            yield record

    def metadata(self) -> dict[str, str]:
        """The ``wingman`` metadata record (empty if there is none)."""
        if self.complete:
            records: Iterable[object] = self._indexed().iter_metadata()
        else:
            records = self._sequential_records()
        for record in records:
            if isinstance(record, Metadata) and record.name == METADATA_NAME:
                return dict(record.metadata)
        return {}

    def channels(self) -> dict[str, str]:
        """Every topic, with its schema name ('' for none)."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        summary = self._indexed().get_summary() if self.complete else None
        if summary is not None:
            schemas, channels = dict(summary.schemas), dict(summary.channels)
        else:
            for record in self._sequential_records():
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
        return {
            c.topic: (schemas[c.schema_id].name if c.schema_id in schemas else "")
            for c in channels.values()
        }

    def _raw(self) -> Iterator[tuple[Schema | None, Channel, Message]]:
        if self.complete:
            yield from self._indexed().iter_messages(log_time_order=True)
            return
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in self._sequential_records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    log.warning("%s: message on unknown channel %d", self.path, record.channel_id)
                    continue
                yield schemas.get(channel.schema_id), channel, record

    def messages(
        self, keys: Sequence[str] | None = None, *, decode: bool = True, derived: bool = False
    ) -> Iterator[RecordedMessage]:
        """The messages whose key matches one of ``keys`` (key expressions; all if None).

        ``derived``: also every message of the derived Foxglove channels, which
        no key matches (decoded as plain JSON).
        """
        wanted = KeyFilter(keys)
        for schema, channel, message in self._raw():
            if not (wanted(channel.topic) or (derived and is_derived_topic(channel.topic))):
                continue
            schema_name = schema.name if schema is not None else ""
            data = bytes(message.data)
            yield RecordedMessage(
                key=channel.topic,
                log_time_ns=message.log_time,
                publish_time_ns=message.publish_time,
                message=_decode(schema_name, data) if decode else None,
                data=data,
                schema_name=schema_name,
            )


def _decode(schema_name: str, data: bytes) -> BaseModel | Any:
    model = model_for_schema_name(schema_name)
    if model is not None:
        try:
            return model.model_validate_json(data)
        except ValidationError:
            pass
    try:
        return parse_json(data)
    except ValueError:
        return data


def recording_parts(path: str | Path) -> list[Path]:
    """The files of a recording: ``path`` itself if it exists, else its numbered parts."""
    path = Path(path)
    if path.exists():
        return [path]
    parts: list[Path] = []
    while part_path(path, len(parts)).exists():
        parts.append(part_path(path, len(parts)))
    if not parts:
        raise FileNotFoundError(f"no recording at {path} (nor {part_path(path, 0)})")
    return parts


def recorded_keys(
    paths: str | Path | Iterable[str | Path], keys: Sequence[str] | None = None
) -> list[str]:
    """Every key of one recording or several that matches ``keys`` (all if None).

    Derived Foxglove topics are not keys and are never listed.
    """
    if isinstance(paths, str | Path):
        paths = [paths]
    wanted = KeyFilter(keys)
    topics: dict[str, None] = {}
    for given in paths:
        for path in recording_parts(given):
            with Recording(path) as recording:
                topics.update((t, None) for t in recording.channels() if wanted(t))
    return list(topics)


def read_messages(
    paths: str | Path | Iterable[str | Path],
    keys: Sequence[str] | None = None,
    *,
    decode: bool = True,
    derived: bool = False,
) -> Iterator[RecordedMessage]:
    """Every message of one recording or several, file after file.

    A path that names no file but has numbered parts (``run.mcap`` for
    ``run_000.mcap``, ``run_001.mcap``, ...) stands for all of them. Derived
    Foxglove channels are left out unless ``derived``.
    """
    if isinstance(paths, str | Path):
        paths = [paths]
    for given in paths:
        for path in recording_parts(given):
            with Recording(path) as recording:
                yield from recording.messages(keys, decode=decode, derived=derived)
