"""The paper's law as a stateful :class:`~shared.laws.protocol.ControlLaw`, with hysteresis.

Eq. 8 alone converges the moment ``|T| ≤ Δ`` and ``|θ| ≤ δ`` and re-engages the
moment either is exceeded. On a drone whose hover drifts that chatters between
hover and move at the edge of the band. Here convergence is latched: once the
paper's criterion holds, the law stays converged (hover) until ``|T|`` exceeds
``reengage·Δ`` or ``|θ|`` exceeds ``reengage·δ`` (1.5 by default).

The velocities are accepted for the common interface and ignored: the paper's
law is purely proportional.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from shared.errors import GeometryError
from shared.geometry import FloatArray, FormationError
from shared.laws.paper import PaperGains, Tolerance, paper_command


class LatchedPaperLaw:
    """Eq. 8 (:func:`~shared.laws.paper.paper_command`) with a re-engage hysteresis.

    Args:
        gains: Eq. 8's κ.
        tolerance: Δ and δ.
        reengage: re-engage beyond this multiple of Δ or δ (at least 1).
    """

    def __init__(
        self,
        gains: PaperGains | None = None,
        tolerance: Tolerance | None = None,
        reengage: float = 1.5,
    ) -> None:
        if not (math.isfinite(reengage) and reengage >= 1.0):
            raise GeometryError(f"reengage must be a finite factor >= 1, got {reengage!r}")
        self.gains = gains or PaperGains()
        self.tolerance = tolerance or Tolerance()
        self.reengage = reengage
        self.converged = False

    def reset(self) -> None:
        """Forget the latch."""
        self.converged = False

    def step(
        self,
        error: FormationError,
        slave_velocity_world: npt.ArrayLike = (0.0, 0.0, 0.0),
        goal_velocity_world: npt.ArrayLike = (0.0, 0.0, 0.0),
        dt: float = 0.0,
        goal_yaw_rate: float = 0.0,
        goal_acceleration_world: npt.ArrayLike = (0.0, 0.0, 0.0),
        goal_offset_world: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> tuple[FloatArray, bool]:
        """``(u, converged)``: Eq. 8, or zero (hover) while latched converged."""
        cmd = paper_command(error, self.gains, self.tolerance)
        if self.converged:
            tol = self.tolerance
            if (
                float(error.distance_m) > self.reengage * tol.position_m
                or abs(float(error.theta)) > self.reengage * tol.yaw_rad
            ):
                self.converged = False
                # Past the wider band the paper's criterion cannot hold.
                return cmd.u, False
            u = np.zeros(4)
            u.setflags(write=False)
            return u, True
        self.converged = cmd.converged
        return cmd.u, cmd.converged
