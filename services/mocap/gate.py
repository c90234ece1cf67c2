"""Which mocap readings to trust: pure, no I/O, every time passed in (integer ns).

Per body, each frame's reading goes through :meth:`Gate.observe`:

* A reading with NaN or infinity, or a zero quaternion, is dropped (counted in
  ``nonfinite``) and the body is treated as missing from that frame.
* A body missing from a frame is ``tracked: false, quality: stale``.
* A reading farther from the last trusted position than
  ``max_speed_mps * dt + jump_margin_m`` (``dt`` since that trusted reading) is
  ``tracked: false, quality: jump`` (counted in ``jumps``). It becomes trusted
  again once a reading is back within reach of the last trusted position, or once
  ``settle_frames`` consecutive readings agree with each other (the body really
  is somewhere new); since ``dt`` grows, a body reappearing after an occlusion is
  trusted at once unless it moved faster than ``max_speed_mps`` meanwhile.
* :meth:`Gate.expire` reports, as stale, every body that no frame has mentioned
  for longer than ``stale_after_ns`` (the stream has stopped).

An untrusted verdict carries the last trusted pose, never the suspect reading,
so nothing untrusted can be mistaken for a fresh measurement.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

from shared.models.base import Quaternion, Vec3

Quality = Literal["ok", "jump", "stale"]


@dataclass(frozen=True)
class GateConfig:
    """The gate's thresholds."""

    max_speed_mps: float = 5.0
    jump_margin_m: float = 0.05
    stale_after_ns: int = 200_000_000
    settle_frames: int = 3

    def reach(self, dt_ns: int) -> float:
        """How far a body may move in ``dt_ns``, m."""
        return self.max_speed_mps * max(0, dt_ns) / 1e9 + self.jump_margin_m


class Verdict(NamedTuple):
    """What to publish for one body: its pose and whether to trust it.

    ``measured_ns`` is when ``position`` was measured (the last trusted reading
    when ``tracked`` is false).
    """

    body: str
    position: Vec3
    quaternion: Quaternion
    tracked: bool
    quality: Quality
    measured_ns: int


@dataclass(slots=True)
class _Body:
    position: Vec3 | None = None
    quaternion: Quaternion | None = None
    trusted_ns: int = 0
    mentioned_ns: int = 0
    candidate: Vec3 | None = None
    candidate_ns: int = 0
    candidate_count: int = 0
    quality: Quality = "stale"


def finite_pose(
    position: Sequence[float] | None, quaternion: Sequence[float] | None
) -> tuple[Vec3, Quaternion] | None:
    """The pose with a unit quaternion, or None if anything is non-finite or degenerate."""
    if position is None or quaternion is None:
        return None
    try:
        x, y, z = position
        qx, qy, qz, qw = quaternion
        x, y, z = float(x), float(y), float(z)
        qx, qy, qz, qw = float(qx), float(qy), float(qz), float(qw)
    except (TypeError, ValueError):
        return None
    isfinite = math.isfinite
    if not (isfinite(x) and isfinite(y) and isfinite(z)):
        return None
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)  # NaN or inf if any part is
    if not isfinite(norm) or norm < 1e-6:
        return None
    return (x, y, z), (qx / norm, qy / norm, qz / norm, qw / norm)


@dataclass
class Gate:
    """The per-body gate state; feed it readings with :meth:`observe`."""

    config: GateConfig = field(default_factory=GateConfig)
    nonfinite: int = 0
    jumps: int = 0
    _bodies: dict[str, _Body] = field(default_factory=dict)

    def observe(
        self,
        body: str,
        position: Sequence[float] | None,
        quaternion: Sequence[float] | None,
        t_ns: int,
    ) -> Verdict | None:
        """Judge ``body``'s reading at ``t_ns`` (None: missing from the frame).

        Returns None only for a body that has never had a trusted reading and
        still has none: there is no pose to report for it.

        This runs for every body of every frame (50 bodies at 1 kHz): a body's
        state is made once, not per call, and a jump's handling is apart.
        """
        state = self._bodies.get(body)
        if state is None:
            state = self._bodies[body] = _Body()
        state.mentioned_ns = t_ns
        pose = finite_pose(position, quaternion)
        if pose is None:
            if position is not None and quaternion is not None:
                self.nonfinite += 1
            state.candidate = None
            state.candidate_count = 0
            return self._untrusted(body, state, "stale")
        p, q = pose
        last = state.position
        if last is not None and math.dist(p, last) > self.config.reach(t_ns - state.trusted_ns):
            return self._jump(body, state, p, q, t_ns)
        return self._trust(body, state, p, q, t_ns)

    def _jump(self, body: str, state: _Body, p: Vec3, q: Quaternion, t_ns: int) -> Verdict | None:
        """A reading out of reach of the last trusted one: gate it, unless it has settled."""
        self.jumps += 1
        if state.candidate is not None and math.dist(p, state.candidate) <= self.config.reach(
            t_ns - state.candidate_ns
        ):
            state.candidate_count += 1
        else:
            state.candidate_count = 1
        state.candidate, state.candidate_ns = p, t_ns
        if state.candidate_count >= self.config.settle_frames:
            return self._trust(body, state, p, q, t_ns)
        return self._untrusted(body, state, "jump")

    def expire(self, t_ns: int) -> list[Verdict]:
        """Every body with a pose that no frame has mentioned for over ``stale_after_ns``."""
        out: list[Verdict] = []
        for body, state in self._bodies.items():
            if state.position is None:
                continue
            if t_ns - state.mentioned_ns > self.config.stale_after_ns:
                verdict = self._untrusted(body, state, "stale")
                if verdict is not None:
                    out.append(verdict)
        return out

    def quality(self, body: str) -> Quality | None:
        """The body's latest quality (None: never observed)."""
        state = self._bodies.get(body)
        return None if state is None else state.quality

    def _trust(self, body: str, state: _Body, p: Vec3, q: Quaternion, t_ns: int) -> Verdict:
        state.position, state.quaternion, state.trusted_ns = p, q, t_ns
        state.candidate = None
        state.candidate_count = 0
        state.quality = "ok"
        return Verdict(body, p, q, True, "ok", t_ns)

    def _untrusted(self, body: str, state: _Body, quality: Quality) -> Verdict | None:
        state.quality = quality
        if state.position is None or state.quaternion is None:
            return None
        return Verdict(body, state.position, state.quaternion, False, quality, state.trusted_ns)
