"""The Zenoh layer over a real router on loopback, with real processes."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import pytest

from shared.bus import Bus, ZenohOptions
from shared.keys import Keys
from shared.models import FlightCommand, FormationAssignment, FormationSpec
from tests.support.procs import env_for_child, running, wait_for

pytestmark = pytest.mark.integration

PUBLISHER = """
import sys, time
from shared.bus import Bus, ZenohOptions
from shared.models import FlightCommand
endpoint, prefix = sys.argv[1], sys.argv[2]
with Bus(ZenohOptions(connect=(endpoint,), prefix=prefix)) as bus:
    bus.alive("test", "publisher")
    pub = bus.publisher(bus.keys.command("d1"))
    seq = 0
    while True:
        seq += 1
        pub.put(FlightCommand(drone="d1", seq=seq, stamp_ns=time.time_ns(), mode="move",
                              u=(0.5, 0.0, 0.0, -0.25), source="test"))
        time.sleep(0.02)
"""


def test_two_processes_exchange_a_model(bus: Bus, zenoh_router: str, tmp_path: Path) -> None:
    got: list[FlightCommand] = []
    bus.subscribe(bus.keys.command("d1"), FlightCommand, got.append)
    script = tmp_path / "pub.py"
    script.write_text(PUBLISHER)
    with running([sys.executable, str(script), zenoh_router, "wingman"]):
        wait_for(lambda: len(got) >= 3, what="commands from the other process")
        alive = wait_for(lambda: bus.alive_now(bus.keys.alive("test", "*")), what="liveliness")
    assert alive == ["wingman/alive/test/publisher"]
    assert got[0].u == (0.5, 0.0, 0.0, -0.25)
    assert [c.seq for c in got] == sorted(c.seq for c in got)


def test_malformed_payloads_are_counted_and_dropped(bus: Bus, zenoh_router: str) -> None:
    got: list[FlightCommand] = []
    key = bus.keys.command("d2")
    bus.subscribe(key, FlightCommand, got.append)
    good = FlightCommand(drone="d2", seq=1, stamp_ns=1, mode="hover", source="test")
    with Bus(ZenohOptions(connect=(zenoh_router,))) as other:
        # NaN, out of range, not JSON, wrong model: all dropped, none raises.
        for bad in (
            b"not json",
            b'{"v":1}',
            good.model_dump_json().replace('"seq":1', '"seq":-1').encode(),
            good.model_dump_json().replace("[0.0,0.0,0.0,0.0]", "[NaN,0,0,0]").encode(),
        ):
            other.put(key, bad)
        other.put(key, good)
        wait_for(lambda: got, what="the good command")
    assert got == [good]
    assert bus.dropped.counts[key] == 4


def test_only_filters_keys_before_decoding(bus: Bus, zenoh_router: str) -> None:
    got: list[FlightCommand] = []
    wanted = bus.keys.command("d5")
    bus.subscribe(bus.keys.command("*"), FlightCommand, got.append, only=lambda k: k == wanted)
    good = FlightCommand(drone="d5", seq=1, stamp_ns=1, mode="hover", source="test")
    with Bus(ZenohOptions(connect=(zenoh_router,))) as other:
        other.put(bus.keys.command("d4"), b"not json")  # refused: not even decoded
        other.put(bus.keys.command("d4"), good.model_copy(update={"drone": "d4"}))
        other.put(wanted, b"not json")  # accepted, so decoded and dropped
        other.put(wanted, good)
        wait_for(lambda: got, what="the wanted key's command")
    assert got == [good]
    assert bus.dropped.counts == {wanted: 1}


def test_a_failing_callback_does_not_stop_the_subscriber(bus: Bus, zenoh_router: str) -> None:
    seen = threading.Semaphore(0)

    def callback(cmd: FlightCommand) -> None:
        seen.release()
        raise RuntimeError("boom")

    key = bus.keys.command("d3")
    bus.subscribe(key, FlightCommand, callback)
    with Bus(ZenohOptions(connect=(zenoh_router,))) as other:
        for seq in (1, 2):
            other.put(key, FlightCommand(drone="d3", seq=seq, stamp_ns=1, mode="hover", source="t"))
        assert seen.acquire(timeout=5) and seen.acquire(timeout=5)


def test_queryable_answers_late_joiners(bus: Bus, zenoh_router: str) -> None:
    spec = FormationSpec(master="pointer", shape="square")
    stored = {
        "d1": FormationAssignment(
            drone="d1", revision=3, spec=spec, assigned_at_ns=1, assigned_by="t"
        )
    }
    bus.serve(
        bus.keys.formation("**"),
        lambda _sel: [(bus.keys.formation(d), a) for d, a in stored.items()],
    )
    with Bus(ZenohOptions(connect=(zenoh_router,))) as late:
        replies = wait_for(
            lambda: late.query(late.keys.formation("d1"), FormationAssignment),
            what="queryable reply",
        )
    assert replies == [stored["d1"]]


def test_prefixes_keep_two_fleets_apart(zenoh_router: str) -> None:
    got: list[FlightCommand] = []
    cmd = FlightCommand(drone="d1", seq=1, stamp_ns=1, mode="hover", source="t")
    with (
        Bus(ZenohOptions(connect=(zenoh_router,), prefix="lab-a")) as a,
        Bus(ZenohOptions(connect=(zenoh_router,), prefix="lab-b")) as b,
    ):
        a.subscribe(a.keys.command("*"), FlightCommand, got.append)
        b.put(b.keys.command("d1"), cmd.model_copy(update={"seq": 2}))
        a.put(a.keys.command("d1"), cmd)
        wait_for(lambda: got, what="own fleet's command")
    assert [c.seq for c in got] == [1]
    assert Keys("lab-a").command("d1") == "lab-a/drones/d1/cmd"


def test_a_delete_reaches_raw_subscribers_as_a_delete(bus: Bus, zenoh_router: str) -> None:
    events: list[tuple[str, str, bytes]] = []
    key = bus.keys.formation("d6")
    bus.subscribe_raw(
        key,
        lambda k, payload: events.append(("put", k, payload)),
        lambda k: events.append(("delete", k, b"")),
    )
    only_puts: list[bytes] = []
    bus.subscribe_raw(key, lambda _k, payload: only_puts.append(payload))  # deletes ignored
    with Bus(ZenohOptions(connect=(zenoh_router,))) as other:
        other.put(key, b'{"ready":"made"}')
        other.delete(key)
        wait_for(lambda: len(events) == 2, what="the put and the delete")
    assert events == [("put", key, b'{"ready":"made"}'), ("delete", key, b"")]
    assert only_puts == [b'{"ready":"made"}']


BURST = 60
BIG = b'"' + b"x" * 60_000 + b'"'


def _burst_at_a_held_subscriber(
    bus: Bus, zenoh_router: str, send: str, count: int = BURST
) -> tuple[list[bytes], bool]:
    """Send ``count`` 60 kB messages to a subscriber whose callback is held at first.

    While it is held its session reads nothing, the router's queue towards it
    fills, and Zenoh's congestion policy decides: drop, or wait for room. A
    blocking sender is let through 0.5 s on; a dropping one only once its burst
    is out. Then a one-shot ``end`` follows on the same queue. Returns what
    arrived before ``end``, and whether the burst was out while still held.
    """
    got: list[bytes] = []
    release = threading.Event()
    key = bus.keys.formation("d7")

    def on_put(_key: str, payload: bytes) -> None:
        # Held for longer than a dropping burst takes: each of its puts may wait
        # TX_QUEUE's wait_before_drop (20 ms) for room before it is dropped.
        release.wait(30)
        got.append(payload)

    bus.subscribe_raw(key, on_put)
    with Bus(ZenohOptions(connect=(zenoh_router,))) as other:
        release.set()

        def probed() -> bool:
            other.put(key, b"probe")
            return bool(got)

        wait_for(probed, what="the subscription")
        release.clear()
        got.clear()
        blocking = send != "stream publisher"
        if blocking:
            threading.Timer(0.5, release.set).start()
        if send == "put":
            for _ in range(count):
                other.put(key, BIG)
        else:
            publisher = other.raw_publisher(key, block=blocking)
            for _ in range(count):
                publisher.put(BIG)
        out_while_held = not release.is_set()
        release.set()
        other.put(key, b"end")
        wait_for(lambda: got and got[-1] == b"end", timeout=40, what="the end of the burst")
    return [g for g in got[:-1] if g != b"probe"], out_while_held  # a late probe of the wait


@pytest.mark.parametrize("send", ["put", "blocking publisher"])
def test_one_shot_messages_wait_for_room_rather_than_drop(
    bus: Bus, zenoh_router: str, send: str
) -> None:
    """A land for each of 50 drones must reach all 50, however loaded the host."""
    arrived, _ = _burst_at_a_held_subscriber(bus, zenoh_router, send)
    assert arrived == [BIG] * BURST


def test_a_stream_publisher_drops_when_the_queues_are_full(bus: Bus, zenoh_router: str) -> None:
    """A stream's next sample supersedes a lost one, so its publisher does not wait for a
    held subscriber: a put finds no room for 20 ms (``TX_QUEUE``), and it is dropped.

    60 MB at a held subscriber: more than the router's queues and the sockets' buffers hold
    (24 MB all fitted once the queues were TX_QUEUE's).
    """
    count = 1000
    arrived, out_while_held = _burst_at_a_held_subscriber(
        bus, zenoh_router, "stream publisher", count
    )
    assert out_while_held, "a stream publisher waited for a held subscriber"
    assert arrived == [BIG] * len(arrived)
    assert len(arrived) < count


def test_raw_publishers_put_bytes_as_they_are(bus: Bus, zenoh_router: str) -> None:
    got: list[tuple[str, bytes]] = []
    bus.subscribe_raw(bus.keys.body_pose("*"), lambda k, payload: got.append((k, payload)))
    count = 500
    with Bus(ZenohOptions(connect=(zenoh_router,))) as other:
        batched = other.raw_publisher(other.keys.body_pose("d1"), express=False)
        wait_for(lambda: batched.put(b"probe") or got, what="the subscription to reach the router")
        # A burst this size can overflow Zenoh's queues, which drop unless told to block.
        burst = other.raw_publisher(other.keys.body_pose("d2"), block=True)
        for i in range(count):
            burst.put(b'{"i":%d}' % i)
        on_d2 = lambda: [p for k, p in got if k == bus.keys.body_pose("d2")]  # noqa: E731
        wait_for(lambda: len(on_d2()) == count, what="every put of the blocking publisher")
        burst.undeclare()
    assert on_d2() == [b'{"i":%d}' % i for i in range(count)]
    assert {p for k, p in got if k == bus.keys.body_pose("d1")} == {b"probe"}


def test_a_failing_raw_callback_does_not_stop_the_subscriber(bus: Bus, zenoh_router: str) -> None:
    seen = threading.Semaphore(0)

    def on_put(_key: str, _payload: bytes) -> None:
        seen.release()
        raise RuntimeError("boom")

    bus.subscribe_raw(bus.keys.command("d7"), on_put)
    with Bus(ZenohOptions(connect=(zenoh_router,))) as other:
        other.put(other.keys.command("d7"), b"1")
        other.put(other.keys.command("d7"), b"2")
        assert seen.acquire(timeout=5) and seen.acquire(timeout=5)


def test_raw_and_typed_queries(bus: Bus, zenoh_router: str) -> None:
    spec = FormationSpec(master="pointer", shape="square")
    stored = FormationAssignment(
        drone="d1", revision=4, spec=spec, assigned_at_ns=1, assigned_by="t"
    )
    bus.serve(bus.keys.formation("**"), lambda _sel: [(bus.keys.formation("d1"), stored)])
    with Bus(ZenohOptions(connect=(zenoh_router,))) as late:
        raw = wait_for(lambda: late.query_raw(late.keys.formation("d1")), what="a raw reply")
        # A reply that does not validate as the model asked for is dropped and counted.
        assert late.query(late.keys.formation("d1"), FlightCommand) == []
        assert late.dropped.counts == {late.keys.formation("d1"): 1}
        assert late.query_raw(late.keys.formation("d9"), timeout_s=0.5) == []
    assert raw == [(bus.keys.formation("d1"), stored.model_dump_json().encode())]


def test_watch_alive_sees_tokens_come_and_go(bus: Bus, zenoh_router: str) -> None:
    bus.alive("test", "early")
    changes: list[tuple[str, bool]] = []
    with Bus(ZenohOptions(connect=(zenoh_router,))) as watcher:
        watcher.watch_alive(lambda key, alive: changes.append((key, alive)))
        early = bus.keys.alive("test", "early")
        wait_for(lambda: (early, True) in changes, what="the token alive before the watch")
        with Bus(ZenohOptions(connect=(zenoh_router,))) as other:
            other.alive("test", "later")
            later = other.keys.alive("test", "later")
            wait_for(lambda: (later, True) in changes, what="a new token")
        wait_for(lambda: (later, False) in changes, what="its session closing")
        only_test: list[tuple[str, bool]] = []
        watcher.watch_alive(lambda k, a: only_test.append((k, a)), watcher.keys.alive("test", "*"))
        wait_for(lambda: only_test, what="the role's tokens")
    assert changes.index((later, True)) < changes.index((later, False))
    assert only_test == [(early, True)]


def test_each_session_has_its_own_zid(bus: Bus, zenoh_router: str) -> None:
    with Bus(ZenohOptions(connect=(zenoh_router,))) as other:
        other.alive("test", other.zid)
        alive = wait_for(lambda: bus.alive_now(bus.keys.alive("test", "*")), what="the token")
        assert alive == [bus.keys.alive("test", other.zid)]
        assert other.zid != bus.zid and other.zid == other.zid
    int(bus.zid, 16)  # hexadecimal


def test_a_closed_bus_refuses_to_be_used(zenoh_router: str) -> None:
    bus = Bus(ZenohOptions(connect=(zenoh_router,)))
    with pytest.raises(RuntimeError, match="not open"):
        bus.delete(bus.keys.formation("d1"))
    bus.open().close()
    with pytest.raises(RuntimeError, match="not open"):
        bus.raw_publisher(bus.keys.mocap_frame())


def test_wingman_help_lists_the_roles() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "services", "--help"],
        env=env_for_child(),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "router" in out
