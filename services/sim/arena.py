"""The simulated arena: every simulated drone and tracked body, stepped together.

The :class:`Arena` owns one :class:`~services.sim.drone.SimDrone` per fleet
drone and one :class:`ScriptedBody` per other fleet body (the hand-held
pointer). :meth:`Arena.step` advances them all by one fixed ``dt``;
:meth:`Arena.run` does so at ``sim.rate_hz`` (200 Hz) on the monotonic clock,
the only clock of the simulator.

Readers on other threads (the NatNet server, the truth publisher) call
:meth:`Arena.poses` or :meth:`Arena.snapshot`; both return the immutable
result of the last completed step, so no lock is needed.

A body other than a drone follows a *motion*: a function of the simulated time
``t`` (s since the arena started) returning its :class:`Pose`. By default it
stands still at its fleet start pose; the pointer scripts replace it with
:meth:`Arena.set_motion`.
"""

from __future__ import annotations

import logging
import math
import selectors
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from services.sim.drone import SimDrone, close_all
from services.sim.dynamics import quaternion_from_euler
from shared.fleet import BodyConfig, Fleet
from shared.geometry import yaw_from_quaternion_floats
from shared.models import BodyTruth, SimTruth
from shared.models.base import Quaternion, Vec3

__all__ = [
    "Arena",
    "BodyMotion",
    "BodySnapshot",
    "Pose",
    "ScriptedBody",
    "as_pose",
    "still",
]

log = logging.getLogger("wingman.sim.arena")


class Pose(NamedTuple):
    """A rigid body's pose: position (m, world, z up) and orientation (x, y, z, w)."""

    position: Vec3
    quaternion: Quaternion


#: A body's pose as a function of the simulated time, s: any (position, quaternion)
#: sequences (a :class:`Pose`, numpy arrays), read by :func:`as_pose`.
BodyMotion = Callable[[float], tuple[Iterable[float], Iterable[float]]]


@dataclass(frozen=True, slots=True)
class BodySnapshot:
    """One body at the end of a step.

    Attributes:
        position: m, world frame.
        quaternion: (x, y, z, w), world frame.
        velocity: m/s, world frame.
        yaw: rad, CCW from world x.
    """

    position: Vec3
    quaternion: Quaternion
    velocity: Vec3
    yaw: float


def as_pose(pose: tuple[Iterable[float], Iterable[float]]) -> Pose:
    """``(position, quaternion)`` of any sequences (tuples, numpy arrays) as a :class:`Pose`.

    The quaternion is normalised.

    Raises:
        ValueError: not 3 + 4 finite numbers, or a zero quaternion.
    """
    position = tuple(float(v) for v in pose[0])
    quaternion = tuple(float(v) for v in pose[1])
    if len(position) != 3 or len(quaternion) != 4:
        raise ValueError("a pose is (position xyz, quaternion xyzw)")
    if not all(math.isfinite(v) for v in (*position, *quaternion)):
        raise ValueError("non-finite pose")
    norm = math.sqrt(sum(v * v for v in quaternion))
    if norm < 1e-9:
        raise ValueError("zero quaternion")
    return Pose(position, tuple(v / norm for v in quaternion))  # type: ignore[arg-type]  # lengths checked


def still(pose: Pose) -> BodyMotion:
    """A motion that keeps ``pose`` for ever."""
    return lambda _t: pose


def start_pose(body: BodyConfig) -> Pose:
    """A fleet body's start pose."""
    return Pose(
        body.start.position, quaternion_from_euler(0.0, 0.0, math.radians(body.start.yaw_deg))
    )


#: One step's numbers: (simulated time s, (id, position, velocity, roll, pitch, yaw) of
#: each drone, (id, snapshot) of each scripted body).
_RawStep = tuple[
    float,
    tuple[tuple[str, Vec3, Vec3, float, float, float], ...],
    tuple[tuple[str, BodySnapshot], ...],
]


class ScriptedBody:
    """A tracked body that is not a drone: it follows a motion function.

    Args:
        ident: its body id.
        motion: its pose as a function of simulated time.
    """

    def __init__(self, ident: str, motion: BodyMotion, start: Pose) -> None:
        self.id = ident
        self.motion = motion
        self.pose = as_pose(start)
        self.velocity: Vec3 = (0.0, 0.0, 0.0)
        self._failed = False

    def step(self, t: float, dt: float) -> None:
        """Move to the motion's pose at ``t`` (s); velocity by finite difference."""
        try:
            new = as_pose(self.motion(t))
        except Exception as exc:
            if not self._failed:
                log.warning("body %s: motion failed (%s); it keeps its last pose", self.id, exc)
                self._failed = True
            self.velocity = (0.0, 0.0, 0.0)
            return
        (nx, ny, nz), (ox, oy, oz) = new.position, self.pose.position
        self.velocity = ((nx - ox) / dt, (ny - oy) / dt, (nz - oz) / dt)
        self.pose = new

    def snapshot(self) -> BodySnapshot:
        """This body now."""
        return BodySnapshot(
            self.pose.position,
            self.pose.quaternion,
            self.velocity,
            yaw_from_quaternion_floats(*self.pose.quaternion),
        )


class Arena:
    """Every simulated body, stepped at a fixed rate.

    Args:
        fleet: the fleet file; its ``sim`` section gives rates, seed and parameters.
        drones: ids of the drones to simulate (default: every fleet drone).
        seed: overrides ``sim.seed``.
        rate_hz: overrides ``sim.rate_hz``.

    Drone ``i`` of the fleet file draws from ``numpy.random.default_rng([seed, i])``,
    so a drone's randomness does not depend on which others are simulated.
    """

    def __init__(
        self,
        fleet: Fleet,
        *,
        drones: Iterable[str] | None = None,
        seed: int | None = None,
        rate_hz: float | None = None,
    ) -> None:
        self.fleet = fleet
        self.rate_hz = float(rate_hz if rate_hz is not None else fleet.sim.rate_hz)
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")
        self.dt = 1.0 / self.rate_hz
        self.seed = int(seed if seed is not None else fleet.sim.seed)
        wanted = None if drones is None else list(drones)
        if wanted is not None:
            for ident in wanted:
                fleet.drone(ident)  # KeyError names the known ones
        self.drones: dict[str, SimDrone] = {}
        for index, config in enumerate(fleet.drones):
            if wanted is not None and config.id not in wanted:
                continue
            rng = np.random.default_rng([self.seed, index])
            self.drones[config.id] = SimDrone(config, fleet.sim.for_drone(config.id), rng)
        self.bodies: dict[str, ScriptedBody] = {
            b.id: ScriptedBody(b.id, still(start_pose(b)), start_pose(b)) for b in fleet.bodies
        }
        self.time_s = 0.0
        self.steps = 0
        self.overruns = 0
        self._raw: _RawStep = (0.0, (), ())
        self._built: tuple[_RawStep | None, float, dict[str, BodySnapshot]] = (None, 0.0, {})
        self._publish_snapshot()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._selector: selectors.BaseSelector | None = None

    # ------------------------------------------------------------------ lifecycle

    def open(self) -> Arena:
        """Bind every drone's UDP ports.

        Raises:
            OSError: a port is taken or an address is not local (nothing stays bound).
        """
        opened: list[SimDrone] = []
        try:
            for drone in self.drones.values():
                drone.open()
                opened.append(drone)
        except OSError:
            close_all(opened)
            raise
        # One readiness check a step for every drone's two ports, instead of two
        # failing reads per drone (at 50 drones and 200 Hz, 20,000 syscalls a second).
        self._selector = selectors.DefaultSelector()
        for drone in opened:
            at_sock, nav_sock = drone.sockets()
            self._selector.register(at_sock, selectors.EVENT_READ, drone.read_at_port)
            self._selector.register(nav_sock, selectors.EVENT_READ, drone.read_navdata_port)
        return self

    def close(self) -> None:
        """Stop the loop (if running) and close every socket."""
        self.stop()
        if self._selector is not None:
            self._selector.close()
            self._selector = None
        close_all(list(self.drones.values()))

    def __enter__(self) -> Arena:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ bodies

    def set_motion(self, body: str, motion: BodyMotion) -> None:
        """Make a non-drone body (e.g. ``pointer``) follow ``motion(t) -> Pose``.

        ``motion`` may return any ``(position, quaternion)`` sequences, e.g. a
        pointer script's ``pose_at`` (``services/sim/pointer.py``).

        Raises:
            KeyError: ``body`` is not a non-drone body of the fleet.
        """
        if body not in self.bodies:
            known = ", ".join(self.bodies) or "none"
            raise KeyError(f"no scripted body '{body}' (known: {known})")
        self.bodies[body].motion = motion

    def drone(self, ident: str) -> SimDrone:
        """The simulated drone ``ident``."""
        return self.drones[ident]

    # ------------------------------------------------------------------ stepping

    def step(self) -> None:
        """Advance every body by one ``dt``: read UDP, run firmware and physics, send navdata."""
        t, dt = self.time_s, self.dt
        if self._selector is not None:
            for key, _ in self._selector.select(0):
                key.data(t)
        for drone in self.drones.values():
            drone.step(t, dt)
        for body in self.bodies.values():
            body.step(t + dt, dt)
        self.steps += 1
        self.time_s = self.steps * dt
        self._publish_snapshot()

    def _publish_snapshot(self) -> None:
        # Only the numbers are taken here, at the step rate; the snapshot (quaternions
        # and all) is built by the first reader of each step, at the readers' rates.
        states = [(ident, d.airframe.state) for ident, d in self.drones.items()]
        raw = tuple((i, s.position, s.velocity, s.roll, s.pitch, s.yaw) for i, s in states)
        bodies = tuple((ident, body.snapshot()) for ident, body in self.bodies.items())
        self._raw = (self.time_s, raw, bodies)  # one reference swap: readers see a whole step

    def snapshot(self) -> tuple[float, dict[str, BodySnapshot]]:
        """(simulated time s, every body) at the end of the last step."""
        raw = self._raw
        built = self._built
        if built[0] is not raw:
            t_s, drones, bodies = raw
            snap = {
                ident: BodySnapshot(
                    position, quaternion_from_euler(roll, pitch, yaw), velocity, yaw
                )
                for ident, position, velocity, roll, pitch, yaw in drones
            }
            snap.update(bodies)
            built = self._built = (raw, t_s, snap)
        return built[1], built[2]

    def poses(self) -> dict[str, Pose]:
        """Every body's pose, by body id: position (m, world z up), quaternion (x, y, z, w)."""
        return {k: Pose(v.position, v.quaternion) for k, v in self.snapshot()[1].items()}

    def truth(self, stamp_ns: int) -> SimTruth:
        """Every body's true state as a :class:`SimTruth` stamped ``stamp_ns``."""
        return SimTruth(
            stamp_ns=stamp_ns,
            bodies=[
                BodyTruth(body=k, position=v.position, velocity=v.velocity, yaw=v.yaw)
                for k, v in self.snapshot()[1].items()
            ],
        )

    # ------------------------------------------------------------------ real time

    def run(self, stop: threading.Event, max_lag_s: float = 0.25) -> None:
        """Step at ``rate_hz`` on the monotonic clock until ``stop`` is set.

        Falling more than ``max_lag_s`` behind re-anchors the schedule (counted
        in ``overruns``) rather than stepping in a burst.
        """
        next_t = time.monotonic()
        while not stop.is_set():
            self.step()
            next_t += self.dt
            delay = next_t - time.monotonic()
            if delay > 0:
                stop.wait(delay)
            elif delay < -max_lag_s:
                self.overruns += 1
                next_t = time.monotonic()

    def start(self) -> threading.Thread:
        """Run :meth:`run` on a daemon thread until :meth:`stop`."""
        if self._thread is not None:
            raise RuntimeError("the arena is already running")
        self._stop.clear()
        self._thread = threading.Thread(
            target=self.run, args=(self._stop,), name="arena", daemon=True
        )
        self._thread.start()
        return self._thread

    def stop(self) -> None:
        """Stop the thread :meth:`start` began, and wait for it (idempotent)."""
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stop.set()
            thread.join()
