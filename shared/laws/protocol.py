"""What the controller asks of a control law, whichever it is."""

from __future__ import annotations

from typing import Protocol

import numpy.typing as npt

from shared.geometry import FloatArray, FormationError


class ControlLaw(Protocol):
    """A stateful law: one instance per slave and assignment revision."""

    converged: bool
    """Whether the slave is converged (hovering in formation) after the last step."""

    def step(
        self,
        error: FormationError,
        slave_velocity_world: npt.ArrayLike,
        goal_velocity_world: npt.ArrayLike,
        dt: float,
        goal_yaw_rate: float = 0.0,
        goal_acceleration_world: npt.ArrayLike = (0.0, 0.0, 0.0),
        goal_offset_world: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> tuple[FloatArray, bool]:
        """``(u, converged)`` for this step; ``u`` is zero when converged (hover)."""
        ...

    def reset(self) -> None:
        """Forget all state."""
        ...
