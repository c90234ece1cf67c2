"""Republishing a recording on its keys, with its original timing.

Message ``i`` is put at ``start + (log_time_i - log_time_0) / speed`` on a
monotonic clock: every deadline is measured from the start, so a late message
never delays the ones after it. A thread reads ahead of the publisher (a bounded
queue), so that opening the next chunk does not delay a message. Each payload is
republished byte for byte on the key it was recorded on. Only keys are played:
the derived Foxglove channels (``/wingman/tf``, ``/wingman/scene``) are not keys,
and the reader's key filter leaves them out (``shared.recording.reader``).

``wingman replay`` is the command; :func:`replay_mocap` plays back only the mocap
keys of a recording. (``wingman mocap --source replay FILE.mcap`` instead reads
the recorded poses and ingests them afresh: ``services/mocap/sources.py``.)
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from shared.bus import Bus, RawPublisher
from shared.keys import ANY_PREFIX, Keys
from shared.recording.reader import RecordedMessage, read_messages, recorded_keys

log = logging.getLogger(__name__)

#: Key expressions of what mocap ingestion publishes, under any prefix.
MOCAP_PATTERNS = (ANY_PREFIX.mocap_frame(), ANY_PREFIX.body_pose("*"))
#: Messages the reader thread may be ahead of the publisher.
READ_AHEAD = 10_000
_END = object()


@dataclass
class ReplayStats:
    """What a replay published."""

    published: Counter[str] = field(default_factory=Counter)
    passes: int = 0
    #: The latest any message went out after its deadline, s.
    max_late_s: float = 0.0

    def total(self) -> int:
        """Messages published across every key."""
        return sum(self.published.values())


class _ReadAhead:
    """Messages of one pass, read by a thread into a bounded queue."""

    def __init__(self, source: Callable[[], Iterable[RecordedMessage]], stop: threading.Event):
        self._queue: queue.Queue[object] = queue.Queue(maxsize=READ_AHEAD)
        self._stop = stop
        self.error: BaseException | None = None
        self._thread = threading.Thread(
            target=self._run, args=(source,), name="replay-reader", daemon=True
        )
        self._thread.start()

    def _run(self, source: Callable[[], Iterable[RecordedMessage]]) -> None:
        try:
            for message in source():
                if not self._put(message):
                    return
        except BaseException as err:  # handed to the publishing thread
            self.error = err
        finally:
            self._put(_END)

    def _put(self, item: object) -> bool:
        """Queue ``item``, waiting while the queue is full; False if stopped first."""
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def __iter__(self) -> Iterator[RecordedMessage]:
        while True:
            try:
                item = self._queue.get(timeout=0.1)
            except queue.Empty:
                if self._stop.is_set():
                    return
                continue
            if item is _END:
                if self.error is not None:
                    raise self.error
                return
            yield item  # type: ignore[misc]  # all but _END on the queue is a RecordedMessage


def _wait_until(deadline: float, stop: threading.Event, clock: Callable[[], float]) -> bool:
    """Sleep until ``deadline`` on ``clock``; False if ``stop`` was set meanwhile."""
    while True:
        remaining = deadline - clock()
        if remaining <= 0:
            return not stop.is_set()
        if stop.wait(remaining):
            return False


def _rewrite(key: str, from_prefix: str | None, to_prefix: str | None) -> str:
    if to_prefix is None or from_prefix is None:
        return key
    return Keys(from_prefix).moved(key, Keys(to_prefix))


def replay(
    bus: Bus,
    paths: str | Path | Sequence[str | Path],
    *,
    keys: Sequence[str] | None = None,
    speed: float = 1.0,
    loop: bool = False,
    stop: threading.Event | None = None,
    from_prefix: str | None = None,
    to_prefix: str | None = None,
    block: bool = True,
    clock: Callable[[], float] = time.monotonic,
) -> ReplayStats:
    """Republish the recording at ``paths`` on ``bus`` with its original timing.

    Args:
        bus: an open bus.
        paths: one file, a split recording's base name, or several of either,
            played one after the other as one timeline.
        keys: key expressions; only matching keys are played (all if None).
        speed: 2.0 plays twice as fast.
        loop: start again after the end, until ``stop``.
        stop: set it to end the replay early (from a signal handler, say).
        from_prefix, to_prefix: republish keys under ``to_prefix`` instead of the
            recorded ``from_prefix``.
        block: True (the default) waits for a full Zenoh queue rather than
            dropping, so that a replay under load loses nothing; False drops, as
            the original publishers do (Zenoh's default).
        clock: monotonic seconds.
    Returns:
        What was published; ``passes`` is 0 if nothing matched.
    """
    if not speed > 0:
        raise ValueError(f"speed must be positive, got {speed}")
    if isinstance(paths, str | Path):
        paths = [paths]
    stop = stop or threading.Event()
    stats = ReplayStats()
    publishers: dict[str, RawPublisher] = {}

    def publisher_for(key: str) -> RawPublisher:
        publisher = publishers.get(key)
        if publisher is None:
            publisher = publishers[key] = bus.raw_publisher(key, express=True, block=block)
        return publisher

    pass_start: float | None = None
    reader_stop = threading.Event()
    try:
        # Declared before the clock starts, so that the first message is not late.
        for key in recorded_keys(paths, keys):
            publisher_for(_rewrite(key, from_prefix, to_prefix))
        while not stop.is_set():
            first_log: int | None = None
            last_offset = 0.0
            reader = _ReadAhead(lambda: read_messages(paths, keys, decode=False), reader_stop)
            for message in reader:
                if first_log is None:
                    first_log = message.log_time_ns
                if pass_start is None:  # the first message of the first pass
                    pass_start = clock()
                offset = (message.log_time_ns - first_log) / 1e9 / speed
                last_offset = max(last_offset, offset)
                if not _wait_until(pass_start + offset, stop, clock):
                    return stats
                late = clock() - (pass_start + offset)
                key = _rewrite(message.key, from_prefix, to_prefix)
                publisher_for(key).put(message.data)
                stats.published[key] += 1
                stats.max_late_s = max(stats.max_late_s, late)
            if first_log is None:
                log.warning("nothing to replay in %s", ", ".join(map(str, paths)))
                return stats
            stats.passes += 1
            if not loop:
                return stats
            # The next pass starts where this one ended.
            assert pass_start is not None
            pass_start += last_offset
        return stats
    finally:
        reader_stop.set()
        for publisher in publishers.values():
            publisher.undeclare()


def replay_mocap(
    bus: Bus,
    paths: str | Path | Sequence[str | Path],
    *,
    speed: float = 1.0,
    loop: bool = False,
    stop: threading.Event | None = None,
    from_prefix: str | None = None,
    to_prefix: str | None = None,
    block: bool = True,
) -> ReplayStats:
    """Replay only what mocap ingestion published (``mocap/frame``, ``bodies/*/pose``)."""
    return replay(
        bus,
        paths,
        keys=MOCAP_PATTERNS,
        speed=speed,
        loop=loop,
        stop=stop,
        from_prefix=from_prefix,
        to_prefix=to_prefix,
        block=block,
    )
