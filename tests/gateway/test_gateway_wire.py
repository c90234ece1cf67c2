"""``wingman gateway`` against a fake drone in the test: what it puts on the wire.

The fake drone is a real UDP peer on its own loopback address; it records every
AT datagram and sends the navdata the test scripts. The gateway is a real
subprocess on a real Zenoh router.
"""

from __future__ import annotations

import itertools
import statistics
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from shared.ardrone import (
    Comwdg,
    Config,
    Ctrl,
    CtrlState,
    DroneState,
    Ftrim,
    NavdataDemo,
    Pcmd,
    Ref,
    make_ctrl_state,
)
from shared.bus import Bus
from shared.host import loopback_block
from shared.models import FlightCommand, FlightMode, Telemetry
from tests.support.ardrone import FakeDrone, write_fleet
from tests.support.procs import running, wait_for, wingman_command

pytestmark = pytest.mark.integration

DEMO = NavdataDemo(
    ctrl_state=make_ctrl_state(CtrlState.LANDED),
    vbat_flying_percentage=80,
    theta=2000.0,
    altitude=0,
)
LANDED = DroneState.NAVDATA_DEMO
FLYING = DroneState.NAVDATA_DEMO | DroneState.FLY


@pytest.fixture
def fake(tmp_path: Path) -> Iterator[FakeDrone]:
    (address,) = loopback_block(1)
    drone = FakeDrone(address)
    try:
        yield drone
    finally:
        drone.close()


@pytest.fixture
def gateway(fake: FakeDrone, zenoh_router: str, tmp_path: Path) -> Iterator[Path]:
    path, _ = write_fleet(tmp_path, zenoh_connect=zenoh_router)
    log = tmp_path / "gateway.log"
    argv = wingman_command(
        "gateway", "--config", str(path), "--drone", "d1", "--address", fake.address,
        "--at-bind", "127.0.0.1:0",
    )  # fmt: skip
    with running(argv, log=log) as proc:
        yield log
        assert proc.poll() is None, log.read_text()


def commander(bus: Bus):
    pub = bus.publisher(bus.keys.command("d1"), block=True)
    seq = [0]

    def send(mode: FlightMode, u=(0.0, 0.0, 0.0, 0.0), age_s: float = 0.0) -> float:
        """Put a command; returns the monotonic time just before the put (the gateway's
        answer can reach the fake drone before a stamp taken after it)."""
        seq[0] += 1
        stamp = time.time_ns() - int(age_s * 1e9)
        cmd = FlightCommand(drone="d1", seq=seq[0], stamp_ns=stamp, mode=mode, u=u, source="t")
        sent = time.monotonic()
        pub.put(cmd)
        return sent

    return send


def pcmds(fake: FakeDrone, since: float = 0.0) -> list[tuple[float, Pcmd]]:
    return [(t, c) for t, _, c in fake.commands(since) if isinstance(c, Pcmd)]


def refs(fake: FakeDrone, since: float = 0.0) -> list[tuple[float, Ref]]:
    return [(t, c) for t, _, c in fake.commands(since) if isinstance(c, Ref)]


def go_demo(fake: FakeDrone, state: DroneState = LANDED) -> None:
    fake.state, fake.demo, fake.streaming = state, DEMO, True


def test_startup_sequence_telemetry_and_liveliness(
    fake: FakeDrone, gateway: Path, bus: Bus
) -> None:
    telemetry: list[Telemetry] = []
    bus.subscribe(bus.keys.telemetry("d1"), Telemetry, telemetry.append)
    wait_for(lambda: len(fake.starts) >= 3, timeout=20, what="three start packets")
    gaps = [b[0] - a[0] for a, b in zip(fake.starts, fake.starts[1:], strict=False)]
    assert all(0.8 <= g <= 1.5 for g in gaps), gaps
    assert wait_for(lambda: any(t.link == "lost" for t in telemetry), what="link lost")
    # Bootstrap packets: the gateway configures the drone, demo navdata among the rest
    # (the sequence itself: tests/gateway/test_gateway_configuration.py).
    fake.state, fake.streaming = DroneState.NAVDATA_BOOTSTRAP, True
    config = Config("general:navdata_demo", "TRUE")
    wait_for(lambda: any(c == config for _, _, c in fake.commands()), what="CONFIG")
    wait_for(lambda: any(c == Ctrl(5, 0) for _, _, c in fake.commands()), what="CTRL 5")
    fake.demo = DEMO
    ok = wait_for(
        lambda: [t for t in telemetry if t.config == "ok" and t.battery_pct == 80],
        what="ok telemetry",
    )
    assert ok[-1].pitch == pytest.approx(-0.0349, abs=1e-3)  # 2 deg nose up
    # One Telemetry per navdata packet.
    n0, s0 = len(telemetry), fake.sequence
    fake.sent_more(15)
    sent = fake.sequence - s0
    wait_for(lambda: len(telemetry) - n0 >= sent - 1, what="a Telemetry per packet")
    assert len(telemetry) - n0 <= sent + 1
    # The command batch repeats every 30 ms, sequence numbers rising.
    since = time.monotonic()
    wait_for(lambda: len(pcmds(fake, since)) >= 30, what="30 PCMDs")
    times = [t for t, _ in pcmds(fake, since)]
    assert 0.025 <= statistics.median(b - a for a, b in itertools.pairwise(times)) <= 0.04
    numbers = [s for _, s, _ in fake.commands()]
    assert numbers == sorted(numbers) and numbers[0] == 1
    assert wait_for(lambda: bus.alive_now(bus.keys.alive("gateway", "d1")), what="liveliness")


def test_pcmd_signs_and_a_stale_command_hovers_within_300_ms(
    fake: FakeDrone, gateway: Path, bus: Bus
) -> None:
    go_demo(fake, FLYING)
    wait_for(lambda: len(pcmds(fake)) > 3, timeout=20, what="PCMDs")
    send = commander(bus)
    sent = send("move", (0.4, 0.3, -0.2, 0.1))
    moves = wait_for(lambda: [(t, c) for t, c in pcmds(fake, sent) if c.progressive], what="move")
    moved_at, first = moves[0]
    assert (first.roll, first.pitch, first.gaz, first.yaw) == pytest.approx(
        (-0.3, -0.4, -0.2, -0.1)
    )
    # "At once" is the session test's (injected clock); here a margin for a loaded machine.
    assert moved_at - sent < 2.0
    hover_at = wait_for(
        lambda: next((t for t, c in pcmds(fake, moved_at) if not c.progressive), None),
        what="hover after the command went stale",
    )
    # The deadline itself is tested on an injected clock; here, a generous margin for load.
    assert 0.25 <= hover_at - sent <= 0.30 + 1.5
    wait_for(lambda: len(pcmds(fake, hover_at)) >= 10, what="PCMDs after the hover")
    assert not any(c.progressive for t, c in pcmds(fake, hover_at))
    # A command already older than the timeout never flies.
    since = send("move", (0.5, 0.0, 0.0, 0.0), age_s=1.0)
    wait_for(lambda: len(pcmds(fake, since)) >= 15, what="PCMDs after the old command")
    assert pcmds(fake, since) and not any(c.progressive for _, c in pcmds(fake, since))


def test_takeoff_trim_emergency_reset_and_comwdg_on_the_wire(
    fake: FakeDrone, gateway: Path, bus: Bus
) -> None:
    telemetry: list[Telemetry] = []
    bus.subscribe(bus.keys.telemetry("d1"), Telemetry, telemetry.append)
    go_demo(fake, LANDED)
    wait_for(lambda: refs(fake), timeout=20, what="REF once navdata is known")
    wait_for(lambda: telemetry and telemetry[-1].config == "ok", what="configured")
    assert not any(r.takeoff for _, r in refs(fake))
    send = commander(bus)
    since = send("takeoff")
    wait_for(lambda: any(r.takeoff for _, r in refs(fake, since)), what="REF takeoff")
    order = [c for _, _, c in fake.commands(since) if isinstance(c, Ftrim | Ref)]
    trim = order.index(Ftrim())  # before it only the landed REFs of earlier batches
    assert order.count(Ftrim()) == 1 and order[trim + 1] == Ref(takeoff=True)
    assert not any(c == Ref(takeoff=True) for c in order[:trim])
    fake.state = FLYING
    fake.sent_more(3)
    since = send("emergency")
    toggled_at = wait_for(
        lambda: next((t for t, r in refs(fake, since) if r.emergency), None), what="bit 8"
    )
    # "At once" (in the command's own batch) is tested on an injected clock in
    # tests/gateway/test_session.py; on the wire, a margin for a loaded machine (a CI
    # run under -n 2 once took 1.03 s to deliver it).
    assert toggled_at - since < 2.0
    wait_for(lambda: len(refs(fake, toggled_at)) > 10, what="REFs after emergency")
    after = [r for _, r in refs(fake, toggled_at)]
    assert after[0].emergency and not any(r.emergency for r in after[1:])  # set once, then clear
    assert not any(r.takeoff for r in after)
    fake.state = DroneState.NAVDATA_DEMO | DroneState.EMERGENCY
    fake.sent_more(3)
    since = send("reset")
    wait_for(lambda: any(r.emergency for _, r in refs(fake, since)), what="reset toggle")
    fake.state = LANDED | DroneState.COM_WATCHDOG
    wait_for(lambda: any(c == Comwdg() for _, _, c in fake.commands(since)), what="COMWDG")


def test_link_loss_restarts_the_sequence_and_junk_is_survived(
    fake: FakeDrone, gateway: Path, bus: Bus, zenoh_router: str
) -> None:
    telemetry: list[Telemetry] = []
    bus.subscribe(bus.keys.telemetry("d1"), Telemetry, telemetry.append)
    go_demo(fake, LANDED)
    wait_for(lambda: telemetry and telemetry[-1].link == "ok", timeout=20, what="ok")
    # Junk navdata and junk payloads: counted and dropped.
    for junk in (b"", b"\x88\x77\x66\x55" + b"\x00" * 30, b"junk" * 100):
        fake.send_navdata(junk)
    for bad in (b"not json", b'{"v":1}', b'{"drone":"d1","seq":-1}'):
        bus.put(bus.keys.command("d1"), bad)
    n = len(telemetry)
    wait_for(lambda: len(telemetry) > n + 3, what="telemetry after junk")
    # Silence: link lost after 500 ms, start packets again, AT numbering from 1.
    starts = len(fake.starts)
    fake.streaming = False
    silent_at = time.monotonic()
    wait_for(lambda: telemetry[-1].link == "lost", what="link lost")
    assert time.monotonic() - silent_at <= 0.5 + 0.3
    wait_for(lambda: len(fake.starts) > starts, what="start packet after the loss")
    restarted = wait_for(lambda: [s for _, s, _ in fake.commands(silent_at) if s == 1])
    assert restarted
    go_demo(fake, LANDED)
    wait_for(lambda: telemetry[-1].link == "ok", what="link back")
