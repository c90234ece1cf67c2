"""The Zenoh layer: one session per process, typed messages on keys.

Every process opens its session the same way::

    parser = argparse.ArgumentParser()
    add_zenoh_arguments(parser)
    args = parser.parse_args()
    with Bus(zenoh_options(args, fleet)) as bus:
        bus.subscribe(bus.keys.body_pose("d1"), BodyPose, on_pose)
        ...

The session is owned by the ``with`` block: leaving it closes the session, which
also stops the callback threads that would otherwise keep the process alive.
Messages are pydantic models sent as JSON (``application/json``). A payload that
does not validate is counted, logged once per key, and dropped; it never raises
into a callback thread.

Two kinds of traffic, two congestion policies. A *stream* (poses, frames,
statuses, telemetry, the controllers' 30 Hz commands) goes through a
:meth:`Bus.publisher` that drops a sample when Zenoh's queues are full: the next
one supersedes it. A *one-shot* message (a ``land`` from the API, an assignment,
a delete, a simulator event) goes through :meth:`Bus.put` or :meth:`Bus.delete`,
or a publisher declared with ``block=True``, which wait for room instead: on a
loaded host a burst of 50 dropping puts was seen to deliver 9.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import threading
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, Literal, TypeVar

import zenoh
from pydantic import BaseModel, ValidationError

from shared.errors import WingmanError
from shared.keys import DEFAULT_PREFIX, Keys

log = logging.getLogger(__name__)

M = TypeVar("M", bound=BaseModel)
E = TypeVar("E")
T = TypeVar("T")
Mode = Literal["client", "peer", "router"]
JSON = zenoh.Encoding.APPLICATION_JSON
BLOCK = zenoh.CongestionControl.BLOCK
#: Zenoh's transmit queues, per link and priority, unless a config file says otherwise.
#: Its defaults (2 batches, and a sample dropped after 1 ms without room) drop about
#: one command in ten at 25 drones on a busy 2-core host, where a router or a
#: subscriber may not run for a millisecond: ``bench.scale`` counts the controllers'
#: ``seq`` against what the gateways took.
TX_QUEUE: dict[str, object] = {
    "transport/link/tx/queue/size/data": 16,
    "transport/link/tx/queue/size/data_high": 16,
    "transport/link/tx/queue/congestion_control/drop/wait_before_drop": 20_000,
}
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"

ENV_CONNECT = "WINGMAN_ZENOH_CONNECT"
ENV_LISTEN = "WINGMAN_ZENOH_LISTEN"
ENV_MODE = "WINGMAN_ZENOH_MODE"
ENV_CONFIG = "WINGMAN_ZENOH_CONFIG"
ENV_PREFIX = "WINGMAN_PREFIX"


@dataclass(frozen=True)
class ZenohOptions:
    """How a process joins the Zenoh network."""

    mode: Mode = "client"
    connect: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    listen: tuple[str, ...] = ()
    multicast_scouting: bool = False
    prefix: str = DEFAULT_PREFIX
    config_file: Path | None = None

    def to_config(self) -> zenoh.Config:
        """The zenoh.Config these options describe (a json5 file, if given, is the base)."""
        conf = zenoh.Config.from_file(str(self.config_file)) if self.config_file else zenoh.Config()
        conf.insert_json5("mode", json.dumps(self.mode))
        conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        conf.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        conf.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        if self.config_file is None:
            for path, value in TX_QUEUE.items():
                conf.insert_json5(path, json.dumps(value))
        return conf


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    """The Zenoh options every process accepts."""
    group = parser.add_argument_group("zenoh")
    group.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to connect to, repeatable (env {ENV_CONNECT}, comma-separated; "
        f"default {DEFAULT_ENDPOINT})",
    )
    group.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (env {ENV_LISTEN})",
    )
    group.add_argument(
        "--mode", choices=["client", "peer", "router"], help=f"session mode (env {ENV_MODE})"
    )
    group.add_argument(
        "--zenoh-config",
        type=Path,
        metavar="FILE",
        help=f"a zenoh json5 config to start from, e.g. for TLS or ACL (env {ENV_CONFIG})",
    )
    group.add_argument(
        "--prefix", help=f"key prefix, so fleets can share a network (env {ENV_PREFIX})"
    )
    group.add_argument(
        "--multicast-scouting",
        action="store_true",
        default=None,
        help="turn multicast scouting on (off by default)",
    )


def _env_list(name: str) -> tuple[str, ...] | None:
    value = os.environ.get(name)
    if value is None:
        return None
    return tuple(item.strip() for item in value.split(",") if item.strip())


def zenoh_options(
    args: argparse.Namespace | None = None,
    fleet_zenoh: object | None = None,
    *,
    default_mode: Mode = "client",
) -> ZenohOptions:
    """Options from, in order of precedence: the command line, the environment,
    the fleet file's ``zenoh`` section (any object with ``connect``, ``listen``,
    ``mode``, ``prefix`` attributes), and the defaults.
    """

    def pick(cli: T | None, env: T | None, fleet_attr: str, default: T) -> T:
        if cli is not None:
            return cli
        if env is not None:
            return env
        value: T | None = (
            getattr(fleet_zenoh, fleet_attr, None) if fleet_zenoh is not None else None
        )
        return default if value is None else value

    cli = vars(args) if args is not None else {}
    connect = pick(cli.get("connect"), _env_list(ENV_CONNECT), "connect", (DEFAULT_ENDPOINT,))
    listen = pick(cli.get("listen"), _env_list(ENV_LISTEN), "listen", ())
    mode = pick(cli.get("mode"), os.environ.get(ENV_MODE), "mode", default_mode)
    prefix = pick(cli.get("prefix"), os.environ.get(ENV_PREFIX), "prefix", DEFAULT_PREFIX)
    config_file = pick(cli.get("zenoh_config"), os.environ.get(ENV_CONFIG), "config_file", None)
    scouting = pick(cli.get("multicast_scouting"), None, "multicast_scouting", False)
    return ZenohOptions(
        mode=mode,
        connect=tuple(connect),
        listen=tuple(listen),
        multicast_scouting=bool(scouting),
        prefix=str(prefix),
        config_file=Path(config_file) if config_file else None,
    )


class Publisher(Generic[M]):
    """Puts models of one type on one key."""

    def __init__(self, publisher: zenoh.Publisher) -> None:
        self._publisher = publisher

    def put(self, message: M) -> None:
        """Serialise and send ``message`` (the publisher was declared with the JSON encoding)."""
        self._publisher.put(message.__pydantic_serializer__.to_json(message))


class RawPublisher:
    """Puts ready-made JSON bytes on one key.

    ``put`` is the zenoh publisher's own bound method, so a put costs one call and
    nothing more; the JSON encoding was declared once with the publisher and is not
    passed again (mocap ingestion's hot path: ``docs/benchmarks.md``).
    """

    __slots__ = ("_publisher", "put")

    def __init__(self, publisher: zenoh.Publisher) -> None:
        self._publisher = publisher
        self.put: Callable[[bytes], None] = publisher.put

    def matching(self) -> bool:
        """Whether some subscriber anywhere hears this key now (with none, Zenoh drops a
        put at the publisher: it costs the network nothing)."""
        return bool(self._publisher.matching_status.matching)  # type: ignore[attr-defined]  # the stub says bool; it is a MatchingStatus

    def undeclare(self) -> None:
        """Stop publishing on the key (closing the bus does it too)."""
        self._publisher.undeclare()


@dataclass
class DropCounter:
    """Malformed payloads per key; each key is logged once at WARNING."""

    counts: Counter[str] = field(default_factory=Counter)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def drop(self, key: str, reason: str) -> None:
        with self._lock:
            self.counts[key] += 1
            first = self.counts[key] == 1
        if first:
            log.warning("dropping malformed payload on %s: %s", key, reason)
        else:
            log.debug("dropping malformed payload on %s: %s", key, reason)

    def total(self) -> int:
        with self._lock:
            return sum(self.counts.values())


def decode(model: type[M], payload: bytes) -> M:
    """Validate one JSON payload as ``model`` (raises pydantic's ValidationError)."""
    return model.model_validate_json(payload)


class SessionError(WingmanError):
    """A Zenoh session could not be opened (no router at the endpoints, a bad config)."""

    def __init__(self, options: ZenohOptions, reason: str) -> None:
        self.reason = reason
        where = ", ".join(options.connect) or "no endpoint"
        super().__init__(f"cannot open a Zenoh session ({options.mode}, to {where}): {reason}")


class Bus:
    """One process's Zenoh session, with typed publish and subscribe.

    Use it as a context manager; the session closes when the block ends.
    """

    def __init__(self, options: ZenohOptions) -> None:
        self.options = options
        self.keys = Keys(options.prefix)
        self.dropped = DropCounter()
        self._session: zenoh.Session | None = None
        self._entities: list[object] = []

    def __enter__(self) -> Bus:
        return self.open()

    def open(self) -> Bus:
        """Open the session, as entering the ``with`` block does; for a bus kept longer."""
        if self._session is None:
            try:
                self._session = zenoh.open(self.options.to_config())
            except zenoh.ZError as err:
                raise SessionError(self.options, str(err).split("  at ")[0]) from None
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        session, self._session = self._session, None
        self._entities.clear()
        if session is not None:
            session.close()

    def _opened(self) -> zenoh.Session:
        """The open zenoh session; only this class touches it."""
        if self._session is None:
            raise RuntimeError("the bus is not open; use it in a 'with' block")
        return self._session

    def _keep(self, entity: E) -> E:
        self._entities.append(entity)
        return entity

    @property
    def zid(self) -> str:
        """This session's Zenoh id."""
        return str(self._opened().zid())

    def publisher(
        self, key: str, *, express: bool = True, block: bool = False
    ) -> Publisher[BaseModel]:
        """A typed publisher on ``key``. ``express`` sends at once, unbatched.

        ``block`` waits when Zenoh's queues are full instead of dropping: for a
        publisher of one-shot messages, where no later sample supersedes a lost one.
        """
        return Publisher(self._declare_publisher(key, express=express, block=block))

    def raw_publisher(self, key: str, *, express: bool = True, block: bool = False) -> RawPublisher:
        """A publisher of ready-made JSON bytes on ``key`` (mocap's fast path, replay).

        ``block`` waits when Zenoh's queues are full instead of dropping (its default).
        """
        return RawPublisher(self._declare_publisher(key, express=express, block=block))

    def _declare_publisher(
        self, key: str, *, express: bool, block: bool = False
    ) -> zenoh.Publisher:
        congestion = BLOCK if block else zenoh.CongestionControl.DROP
        return self._keep(
            self._opened().declare_publisher(
                key, encoding=JSON, express=express, congestion_control=congestion
            )
        )

    def put(self, key: str, message: BaseModel | bytes) -> None:
        """Send one one-shot message (bytes: ready-made JSON, sent as they are) at once.

        It waits for room in Zenoh's queues rather than being dropped.
        """
        payload = message if isinstance(message, bytes) else message.model_dump_json().encode()
        self._opened().put(key, payload, encoding=JSON, congestion_control=BLOCK, express=True)

    def delete(self, key: str) -> None:
        """Delete ``key``: subscribers get a sample of kind DELETE, without payload.

        Like :meth:`put`, it waits for room rather than being dropped.
        """
        self._opened().delete(key, congestion_control=BLOCK, express=True)

    def subscribe(
        self,
        key: str,
        model: type[M],
        callback: Callable[[M], None],
        *,
        only: Callable[[str], bool] | None = None,
    ) -> zenoh.Subscriber[None]:
        """Call ``callback`` with each valid ``model`` on ``key``; drop and count the rest.

        ``only``, if given, is asked first with each sample's key: a sample it
        refuses is ignored without being decoded (a wildcard subscription of
        which one key matters now).
        """

        def on_sample(sample: zenoh.Sample) -> None:
            if only is not None and not only(str(sample.key_expr)):
                return
            try:
                message = decode(model, sample.payload.to_bytes())
            except ValidationError as err:
                self.dropped.drop(str(sample.key_expr), _short(err))
                return
            try:
                callback(message)
            except Exception:
                log.exception("callback for %s failed", sample.key_expr)

        return self._keep(self._opened().declare_subscriber(key, on_sample))

    def subscribe_raw(
        self,
        key: str,
        on_put: Callable[[str, bytes], object],
        on_delete: Callable[[str], object] | None = None,
    ) -> zenoh.Subscriber[None]:
        """Call ``on_put(key, payload)`` with each put's bytes, undecoded, and
        ``on_delete(key)`` with each delete (ignored if None). A callback that
        raises is logged; the subscription goes on."""
        return self._keep(
            self._opened().declare_subscriber(key, _sample_handler(on_put, on_delete))
        )

    def undeclare(self, subscriber: zenoh.Subscriber[None]) -> None:
        """Undeclare a subscriber of this bus now (closing the bus undeclares them all)."""
        self._entities = [e for e in self._entities if e is not subscriber]
        subscriber.undeclare()

    def alive(self, role: str, ident: str) -> zenoh.LivelinessToken:
        """Declare this process's liveliness token at ``{prefix}/alive/{role}/{ident}``."""
        return self._keep(self._opened().liveliness().declare_token(self.keys.alive(role, ident)))

    def alive_now(self, key: str = "", timeout_s: float = 1.0) -> list[str]:
        """Keys of the liveliness tokens alive now under ``key`` (default: all)."""
        replies = self._opened().liveliness().get(key or self.keys.alive_all(), timeout=timeout_s)
        return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)

    def watch_alive(
        self, on_change: Callable[[str, bool], None], key: str = ""
    ) -> zenoh.Subscriber[None]:
        """Call ``on_change(token_key, alive)`` as liveliness tokens under ``key`` (default:
        all) appear (True) and vanish (False); the tokens alive already come first."""
        handler = _sample_handler(
            lambda token, _payload: on_change(token, True), lambda token: on_change(token, False)
        )
        return self._keep(
            self._opened()
            .liveliness()
            .declare_subscriber(key or self.keys.alive_all(), handler, history=True)
        )

    def serve(
        self, key: str, answer: Callable[[str], Iterable[tuple[str, BaseModel]]]
    ) -> zenoh.Queryable[None]:
        """Answer queries on ``key``: ``answer(selector_key)`` yields (key, message) replies."""

        def on_query(query: zenoh.Query) -> None:
            try:
                for reply_key, message in answer(str(query.key_expr)):
                    query.reply(reply_key, message.model_dump_json().encode(), encoding=JSON)
            except Exception:
                log.exception("queryable %s failed", key)

        return self._keep(self._opened().declare_queryable(key, on_query))

    def query_raw(self, selector: str, timeout_s: float = 1.0) -> list[tuple[str, bytes]]:
        """Ask the queryables on ``selector``: (key, payload) of each good reply, undecoded."""
        return [
            (str(reply.ok.key_expr), reply.ok.payload.to_bytes())
            for reply in self._opened().get(selector, timeout=timeout_s)
            if reply.ok is not None
        ]

    def query(self, selector: str, model: type[M], timeout_s: float = 1.0) -> list[M]:
        """Ask the queryables on ``selector``; malformed replies are dropped and counted."""
        out: list[M] = []
        for key, payload in self.query_raw(selector, timeout_s):
            try:
                out.append(decode(model, payload))
            except ValidationError as err:
                self.dropped.drop(key, _short(err))
        return out


def _sample_handler(
    on_put: Callable[[str, bytes], object], on_delete: Callable[[str], object] | None
) -> Callable[[zenoh.Sample], None]:
    """A zenoh sample callback: puts to ``on_put``, deletes to ``on_delete``; never raises."""
    put = zenoh.SampleKind.PUT  # looked up once: the recorder's runs 10,000 times a second

    def on_sample(sample: zenoh.Sample) -> None:
        try:
            if sample.kind == put:
                on_put(str(sample.key_expr), sample.payload.to_bytes())
            elif on_delete is not None:
                on_delete(str(sample.key_expr))
        except Exception:
            log.exception("callback for %s failed", sample.key_expr)

    return on_sample


def _short(err: ValidationError) -> str:
    first: Mapping[str, Any] = err.errors()[0] if err.errors() else {}
    loc = ".".join(str(p) for p in first.get("loc", ()))
    return f"{err.error_count()} error(s), first at '{loc}': {first.get('msg', err)}"
