"""The latest pose of every tracked body, updated once per mocap frame for every
controller of a process.

A process that holds several drones decodes each ``MocapFrame`` once and puts
it on one :class:`PoseBoard`; each controller then reads its own and its
master's pose in O(1) and asks :meth:`PoseBoard.near` for the bodies inside
its separation radius (one numpy distance over the frame's bodies) instead of
walking every body itself. The fleet's work per frame grows with N, not N².
"""

from __future__ import annotations

import threading
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from shared.geometry import FloatArray
from shared.models import BodyPose, MocapFrame

#: A pose of another body older than this is not used for separation, ns.
OTHERS_FRESH_NS = 500_000_000


class PoseBoard:
    """Every body's latest pose and when it arrived (monotonic ns).

    Written by the frame callback only; read by the controllers in that callback
    and in their timer. A pose stays on the board until a newer one of its
    body replaces it, so a body missing from one frame keeps its last pose.
    """

    def __init__(self) -> None:
        self.poses: dict[str, tuple[BodyPose, int]] = {}
        self.latest_frame: int | None = None
        #: the bodies of the latest frame
        self.frame_bodies: frozenset[str] = frozenset()
        #: (names, positions, arrivals) of the tracked bodies, built on the first
        #: neighbour query after a frame (commands go out on a quarter of the frames)
        self._index: tuple[list[str], FloatArray, npt.NDArray[np.int64]] | None = None
        self._lock = threading.Lock()

    def update(self, frame: MocapFrame, now_ns: int) -> None:
        """Take in every pose of ``frame``, received at ``now_ns``."""
        poses = self.poses
        for pose in frame.bodies:
            poses[pose.body] = (pose, now_ns)
        self.latest_frame = frame.frame_seq
        self.frame_bodies = frozenset(pose.body for pose in frame.bodies)
        with self._lock:
            self._index = None

    def _tracked(self) -> tuple[list[str], FloatArray, npt.NDArray[np.int64]]:
        with self._lock:
            if self._index is None:
                tracked = [(name, p, t) for name, (p, t) in self.poses.items() if p.tracked]
                positions = (
                    np.array([p.position for _, p, _ in tracked], dtype=np.float64)
                    if tracked
                    else np.zeros((0, 3))
                )
                received = np.array([t for _, _, t in tracked], dtype=np.int64)
                self._index = ([name for name, _, _ in tracked], positions, received)
            return self._index

    def get(self, body: str) -> tuple[BodyPose, int] | None:
        """The body's latest pose and its arrival, or None."""
        return self.poses.get(body)

    def near(
        self, position: Iterable[float], radius_m: float, now_ns: int, exclude: str
    ) -> list[tuple[str, tuple[float, float, float]]]:
        """(name, position m world) of each tracked body other than ``exclude`` whose
        pose is fresh and lies within ``radius_m`` of ``position`` (m, world)."""
        names, positions, received = self._tracked()
        if not names:
            return []
        offsets = positions - np.asarray(tuple(position), dtype=np.float64)
        close = np.flatnonzero(
            (np.einsum("ij,ij->i", offsets, offsets) < radius_m * radius_m)
            & (now_ns - received <= OTHERS_FRESH_NS)
        )
        return [
            (names[i], (float(positions[i, 0]), float(positions[i, 1]), float(positions[i, 2])))
            for i in close.tolist()
            if names[i] != exclude
        ]
