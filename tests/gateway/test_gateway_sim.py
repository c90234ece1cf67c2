"""``wingman gateway`` flying ``wingman sim`` drones: real processes, UDP and Zenoh.

Motion is judged on the simulator's ground truth (``wingman/sim/truth``), state
on the gateway's telemetry. The drones start at non-trivial headings, so that
"its own +x" is not a world axis.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from shared.ardrone import CtrlState
from shared.bus import Bus
from shared.models import BodyTruth, FlightCommand, FlightMode, SimTruth, Telemetry
from tests.support.ardrone import write_fleet
from tests.support.procs import running, wait_for, wingman_command

pytestmark = pytest.mark.integration


class Fleetside:
    """The test's view: latest telemetry per drone, latest truth, command publishers."""

    def __init__(self, bus: Bus, drones: list[str]) -> None:
        self.bus = bus
        self.telemetry: dict[str, list[Telemetry]] = {d: [] for d in drones}
        self.truth: SimTruth | None = None
        self._pubs = {d: bus.publisher(bus.keys.command(d), block=True) for d in drones}
        self._seq = 0
        self._held: dict[str, tuple[FlightMode, tuple[float, float, float, float]]] = {}
        self._lock = threading.Lock()
        for d in drones:
            bus.subscribe(bus.keys.telemetry(d), Telemetry, self.telemetry[d].append)
        bus.subscribe(bus.keys.sim_truth(), SimTruth, self._on_truth)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._repeat, daemon=True)
        self._thread.start()

    def _on_truth(self, truth: SimTruth) -> None:
        self.truth = truth

    def body(self, ident: str) -> BodyTruth:
        assert self.truth is not None
        return next(b for b in self.truth.bodies if b.body == ident)

    def last(self, drone: str) -> Telemetry | None:
        items = self.telemetry[drone]
        return items[-1] if items else None

    def send(self, drone: str, mode: FlightMode, u=(0.0, 0.0, 0.0, 0.0)) -> None:
        with self._lock:
            self._seq += 1
            seq = self._seq
        self._pubs[drone].put(
            FlightCommand(drone=drone, seq=seq, stamp_ns=time.time_ns(), mode=mode, u=u, source="t")
        )

    @contextlib.contextmanager
    def holding(self, drone: str, mode: FlightMode, u=(0.0, 0.0, 0.0, 0.0)) -> Iterator[None]:
        """Repeat a command at 30 Hz, as a controller would, for the block."""
        self._held[drone] = (mode, u)
        try:
            yield
        finally:
            self._held.pop(drone, None)

    def _repeat(self) -> None:
        while not self._stop.is_set():
            for drone, (mode, u) in list(self._held.items()):
                self.send(drone, mode, u)
            self._stop.wait(1 / 30)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()

    def state(self, drone: str) -> int | None:
        t = self.last(drone)
        return None if t is None else t.ctrl_state >> 16

    def take_off(self, drone: str) -> None:
        self.send(drone, "takeoff")
        wait_for(
            lambda: (
                (t := self.last(drone)) and t.flying and self.state(drone) == CtrlState.HOVERING
            ),
            timeout=15,
            what=f"{drone} hovering",
        )
        wait_for(
            lambda: (
                0.9 <= self.body(drone).position[2] - self.floor(drone) <= 1.1
                and abs(self.body(drone).velocity[2]) < 0.05
            ),
            what=f"{drone} settled at about 1 m",
        )

    def floor(self, drone: str) -> float:
        return 0.0

    def count(self, drone: str) -> int:
        return len(self.telemetry[drone])

    def packets(self, drone: str, n: int) -> list[Telemetry]:
        """Wait for ``n`` more telemetry messages of ``drone``; return them."""
        start = self.count(drone)
        wait_for(lambda: self.count(drone) >= start + n, what=f"{n} telemetry of {drone}")
        return self.telemetry[drone][start : start + n]

    def moved(self, drone: str, before: BodyTruth, metres: float) -> bool:
        return math.dist(before.position[:2], self.body(drone).position[:2]) >= metres


def displacement(before: BodyTruth, after: BodyTruth, heading: float) -> tuple[float, float]:
    """(forward, left) of the move from ``before`` to ``after`` in a frame of ``heading``."""
    dx = after.position[0] - before.position[0]
    dy = after.position[1] - before.position[1]
    c, s = math.cos(heading), math.sin(heading)
    return c * dx + s * dy, -s * dx + c * dy


def start_gateway(path: Path, drone: str, log: Path, *extra: str):
    return running(
        wingman_command("gateway", "--config", str(path), "--drone", drone, *extra), log=log
    )


@pytest.fixture
def one(tmp_path: Path, zenoh_router: str, bus: Bus) -> Iterator[tuple[Fleetside, Path]]:
    path, _ = write_fleet(tmp_path, yaws_deg=[30.0], zenoh_connect=zenoh_router)
    with running(
        wingman_command("sim", "--config", str(path), "--no-natnet"), log=tmp_path / "sim.log"
    ) as sim:
        side = Fleetside(bus, ["d1"])
        try:
            wait_for(lambda: side.truth is not None, timeout=20, what="sim truth")
            yield side, path
        finally:
            side.close()
        assert sim.poll() is None, (tmp_path / "sim.log").read_text()


def test_fly_forward_left_and_turn_then_hover_when_commands_stop(
    one: tuple[Fleetside, Path], tmp_path: Path
) -> None:
    side, path = one
    with start_gateway(path, "d1", tmp_path / "gw.log", "--at-bind", "127.0.0.1:0"):
        wait_for(
            lambda: side.last("d1") and side.last("d1").config == "ok",
            timeout=20,
            what="configured",
        )
        assert not side.last("d1").flying
        side.take_off("d1")
        assert 0.85 <= side.last("d1").altitude_m <= 1.15
        assert 0.85 <= side.body("d1").position[2] <= 1.15

        heading = side.body("d1").yaw
        assert heading == pytest.approx(math.radians(30), abs=0.05)
        before = side.body("d1")
        with side.holding("d1", "move", (0.6, 0.0, 0.0, 0.0)):
            wait_for(lambda: side.moved("d1", before, 0.6), what="moving")
            assert side.last("d1").velocity_body[0] > 0.2  # its own estimate agrees
            assert side.last("d1").pitch > 0.05  # nose down
        forward, left = displacement(before, side.body("d1"), heading)
        assert forward > 0.5 and abs(left) < 0.25 * forward, (forward, left)

        stopped = time.monotonic()
        wait_for(lambda: side.state("d1") == CtrlState.HOVERING, what="hover when commands stop")
        assert time.monotonic() - stopped <= 0.3 + 0.5  # timeout + batch, navdata, Zenoh
        wait_for(lambda: math.hypot(*side.body("d1").velocity[:2]) < 0.15, what="braked")

        before = side.body("d1")
        with side.holding("d1", "move", (0.0, 0.6, 0.0, 0.0)):
            wait_for(lambda: side.moved("d1", before, 0.6), what="moving")
        forward, left = displacement(before, side.body("d1"), heading)
        assert left > 0.5 and abs(forward) < 0.25 * left, (forward, left)
        wait_for(lambda: math.hypot(*side.body("d1").velocity[:2]) < 0.15, what="braked")

        before = side.body("d1")
        with side.holding("d1", "move", (0.0, 0.0, 0.0, 0.5)):
            wait_for(
                lambda: abs(math.remainder(side.body("d1").yaw - before.yaw, math.tau)) > 0.6,
                what="turning",
            )
            assert side.last("d1").yaw > heading + 0.3  # the drone's own heading too
        turned = math.remainder(side.body("d1").yaw - before.yaw, math.tau)
        assert turned > 0.6  # CCW: yaw grows
        assert math.dist(before.position[:2], side.body("d1").position[:2]) < 0.3

        before = side.body("d1")
        with side.holding("d1", "move", (0.0, 0.0, 0.5, 0.0)):
            wait_for(
                lambda: abs(side.body("d1").position[2] - before.position[2]) > 0.2, what="climb"
            )
        assert side.body("d1").position[2] > before.position[2] + 0.2

        side.send("d1", "land")
        wait_for(lambda: not side.last("d1").flying, timeout=15, what="landed")
        wait_for(lambda: side.body("d1").position[2] < 0.01, what="on the floor")


def test_emergency_drops_the_drone_and_reset_clears_it(
    one: tuple[Fleetside, Path], tmp_path: Path
) -> None:
    side, path = one
    with start_gateway(path, "d1", tmp_path / "gw.log", "--at-bind", "127.0.0.1:0"):
        wait_for(
            lambda: side.last("d1") and side.last("d1").config == "ok",
            timeout=20,
            what="configured",
        )
        side.take_off("d1")
        side.send("d1", "emergency")
        wait_for(lambda: side.last("d1").emergency, what="emergency in telemetry")
        assert not side.last("d1").flying
        wait_for(lambda: side.body("d1").position[2] < 0.01, timeout=3, what="the drop")
        assert all(t.emergency for t in side.packets("d1", 8))  # stays in emergency
        side.send("d1", "reset")
        wait_for(lambda: not side.last("d1").emergency, what="reset")
        assert side.state("d1") == CtrlState.LANDED and not side.last("d1").flying
        side.take_off("d1")  # and it flies again


def test_a_restarted_gateway_resets_the_sequence_and_keeps_control(
    one: tuple[Fleetside, Path], tmp_path: Path
) -> None:
    side, path = one
    with start_gateway(path, "d1", tmp_path / "gw1.log", "--at-bind", "127.0.0.1:0"):
        wait_for(
            lambda: side.last("d1") and side.last("d1").config == "ok",
            timeout=20,
            what="configured",
        )
        side.take_off("d1")
        side.packets("d1", 20)  # the sequence numbers are now well above 1
    # A new process numbers from 1 again; the drone must accept it.
    with start_gateway(path, "d1", tmp_path / "gw2.log", "--at-bind", "127.0.0.1:0"):
        n = len(side.telemetry["d1"])
        wait_for(lambda: len(side.telemetry["d1"]) > n + 5, timeout=20, what="new link")
        assert side.last("d1").flying  # adopted, not landed on start-up
        side.send("d1", "land")
        wait_for(lambda: not side.last("d1").flying, timeout=15, what="landed by the new gateway")


def test_three_drones_three_gateways(tmp_path: Path, zenoh_router: str, bus: Bus) -> None:
    yaws = [-90.0, 45.0, 160.0]
    path, _ = write_fleet(tmp_path, drones=3, yaws_deg=yaws, zenoh_connect=zenoh_router)
    drones = ["d1", "d2", "d3"]
    with contextlib.ExitStack() as stack:
        stack.enter_context(
            running(
                wingman_command("sim", "--config", str(path), "--no-natnet"),
                log=tmp_path / "sim.log",
            )
        )
        for d in drones:  # default binds: every gateway's AT port is ephemeral
            stack.enter_context(start_gateway(path, d, tmp_path / f"gw-{d}.log"))
        side = Fleetside(bus, drones)
        stack.callback(side.close)
        for d in drones:
            wait_for(lambda d=d: side.last(d) and side.last(d).config == "ok", timeout=30, what=d)  # type: ignore[misc]  # mypy: a lambda with a default
        for d in drones:
            side.send(d, "takeoff")
        for d in drones:
            side.take_off(d)
        before = {d: side.body(d) for d in drones}
        with (
            side.holding("d1", "move", (0.6, 0.0, 0.0, 0.0)),
            side.holding("d2", "move", (0.0, 0.6, 0.0, 0.0)),
            side.holding("d3", "move", (0.0, 0.0, 0.0, -0.5)),
        ):
            wait_for(
                lambda: (
                    side.moved("d1", before["d1"], 0.6)
                    and side.moved("d2", before["d2"], 0.6)
                    and abs(math.remainder(side.body("d3").yaw - before["d3"].yaw, math.tau)) > 0.6
                ),
                what="all three manoeuvres",
            )
        f1, l1 = displacement(before["d1"], side.body("d1"), math.radians(yaws[0]))
        f2, l2 = displacement(before["d2"], side.body("d2"), math.radians(yaws[1]))
        turned = math.remainder(side.body("d3").yaw - before["d3"].yaw, math.tau)
        assert f1 > 0.5 and abs(l1) < 0.25 * f1, (f1, l1)
        assert l2 > 0.5 and abs(f2) < 0.25 * l2, (f2, l2)
        assert turned < -0.6  # vyaw < 0: clockwise
        moved3 = math.dist(before["d3"].position[:2], side.body("d3").position[:2])
        assert moved3 < 0.3
        for d in drones:
            side.send(d, "land")
        for d in drones:
            wait_for(lambda d=d: not side.last(d).flying, timeout=15, what=f"{d} landed")  # type: ignore[misc]  # mypy: a lambda with a default
