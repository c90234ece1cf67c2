"""The master's motion, played live: a ``--pointer`` script on the runner's clock.

The simulator runs with ``--pointer still --live``: the pointer stays at its
start pose until a ``PointerSet`` on ``{prefix}/sim/pointer/set`` moves it. A
:class:`PointerPlayer` evaluates one of the simulator's own scripts
(:func:`services.sim.pointer.parse_pointer_script`) at the runner's time and
puts the pose there ``rate_hz`` times a second (twice the mocap rate, so every
mocap frame sees a pose at most half a frame old). The script's clock starts
when the runner says, not when the simulator started: a step of the experiment
can then begin at a known moment (after the take-off, at the assignment).

A script is played relative to its first pose: ``pose(t) = script(t) -
script(0) + origin`` (yaw likewise), ``origin`` being where the pointer is when
it starts (its start pose, or where the previous script left it). Scripts that
already start at their origin (``fig4``, ``fig5``, ``line``) are unchanged; a
``circle``, which starts one radius from its centre, is shifted so that it
starts where the pointer is instead of jumping there.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from services.sim.pointer import PointerScript, parse_pointer_script
from shared.fleet import Fleet
from shared.geometry import yaw_from_quaternion
from shared.models.base import Vec3
from shared.models.pointer import PointerSet

log = logging.getLogger("wingman.experiment")


@dataclass(frozen=True)
class PointerPose:
    """The pointer's world position (m) and yaw (rad, CCW from x)."""

    position: Vec3
    yaw: float


class RelativeScript:
    """A script moved so that it starts at ``origin``."""

    def __init__(self, spec: str, fleet: Fleet, origin: PointerPose) -> None:
        self.spec = spec
        self._script: PointerScript = parse_pointer_script(spec, fleet)
        p0, q0 = self._script.pose_at(0.0)
        self._p0 = np.asarray(p0, dtype=float)
        self._yaw0 = yaw_from_quaternion(q0)
        self.origin = origin

    def pose(self, t: float) -> PointerPose:
        """The pointer's pose ``t`` s after the script starts."""
        p, q = self._script.pose_at(max(0.0, t))
        shifted = np.asarray(p, dtype=float) - self._p0 + np.asarray(self.origin.position)
        yaw = self.origin.yaw + (yaw_from_quaternion(q) - self._yaw0)
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        return PointerPose((float(shifted[0]), float(shifted[1]), float(shifted[2])), yaw)


def start_pose(fleet: Fleet) -> PointerPose:
    """The pointer's start pose in the fleet file."""
    body = next(b for b in fleet.bodies if b.id == "pointer")
    x, y, z = body.start.position
    return PointerPose((float(x), float(y), float(z)), math.radians(body.start.yaw_deg))


class PointerPlayer:
    """Puts a script's poses on the bus from a thread, until the script's end or :meth:`stop`.

    Args:
        script: what to play.
        put: sends one ``PointerSet`` (e.g. a :class:`shared.bus.Publisher`'s ``put``).
        rate_hz: poses a second.
        duration_s: stop after this long (None: until :meth:`stop`); the pose at
            exactly ``duration_s`` is the last one put.
    """

    def __init__(
        self,
        script: RelativeScript,
        put: Callable[[PointerSet], None],
        rate_hz: float,
        duration_s: float | None = None,
    ) -> None:
        self.script = script
        self._put = put
        self._period = 1.0 / rate_hz
        self._duration = duration_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pointer", daemon=True)
        self.last = script.origin
        self.sent = 0
        self.late = 0  # ticks that started more than one period late

    def start(self) -> PointerPlayer:
        """Start playing now."""
        self._t0 = time.monotonic()
        self._thread.start()
        return self

    def stop(self) -> PointerPose:
        """Stop (at once) and return the last pose put."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        return self.last

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait for a script with a duration to end; whether it has."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def _send(self, t: float) -> None:
        pose = self.script.pose(t)
        try:
            self._put(PointerSet(position=pose.position, yaw=pose.yaw))
        except Exception:  # a closed session at shutdown must not kill the thread noisily
            log.exception("cannot put the pointer's pose")
            self._stop.set()
            return
        self.last = pose
        self.sent += 1

    def _run(self) -> None:
        tick = 0
        while not self._stop.is_set():
            t = time.monotonic() - self._t0
            if self._duration is not None and t >= self._duration:
                self._send(self._duration)
                return
            self._send(t)
            tick += 1
            delay = self._t0 + tick * self._period - time.monotonic()
            if delay < -self._period:
                self.late += 1
                tick = int((time.monotonic() - self._t0) / self._period) + 1
                delay = self._t0 + tick * self._period - time.monotonic()
            self._stop.wait(max(0.0, delay))
