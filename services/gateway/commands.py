"""Flight commands to AT*PCMD: the FLU-to-AR.Drone mapping, clamping, staleness.

Wingman's ``u = [vx, vy, vz, vyaw]`` is body FLU, normalised to [-1, 1]
(x forward, y left, z up, yaw rate counter-clockwise seen from above). The
AR.Drone's PCMD has its own signs (``docs/protocol.md``): roll > 0 banks right,
pitch > 0 raises the nose (flies backward), gaz > 0 climbs, yaw > 0 turns
clockwise. Hence::

    pitch = -vx     roll = -vy     gaz = +vz     yaw = -vyaw

Everything is clamped to [-1, 1]. A non-finite element, an all-zero ``u``
(as in ardrone_autonomy) or no fresh command gives the hover command (flag 0),
in which the drone brakes and holds its position.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

from shared.ardrone import Pcmd
from shared.models import FlightCommand

__all__ = ["CommandSlot", "HeldCommand", "clamp_unit", "pcmd_for", "pcmd_from_u"]

log = logging.getLogger("wingman.gateway.commands")


def clamp_unit(value: float) -> float:
    """``value`` clamped to [-1, 1], with -0.0 made 0.0 (finite input only)."""
    return max(-1.0, min(1.0, float(value))) + 0.0


def pcmd_from_u(u: Sequence[float]) -> Pcmd:
    """The PCMD for the normalised FLU velocity command ``u = [vx, vy, vz, vyaw]``.

    Returns the hover command (flag 0) when ``u`` is all zero, not four numbers,
    or holds a non-finite number (logged: the models refuse NaN, so it means a bug).
    """
    try:
        values = [float(v) for v in u]
    except (TypeError, ValueError):
        log.warning("command u=%r is not numbers; hovering", u)
        return Pcmd.hover()
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        log.warning("command u=%r is not four finite numbers; hovering", u)
        return Pcmd.hover()
    vx, vy, vz, vyaw = (clamp_unit(v) for v in values)
    if vx == vy == vz == vyaw == 0.0:
        return Pcmd.hover()
    return Pcmd(
        progressive=True,
        roll=clamp_unit(-vy),
        pitch=clamp_unit(-vx),
        gaz=vz,
        yaw=clamp_unit(-vyaw),
    )


def pcmd_for(command: FlightCommand | None) -> Pcmd:
    """The PCMD to repeat for the command in force: its ``u`` in mode ``move``, else hover."""
    if command is None or command.mode != "move":
        return Pcmd.hover()
    return pcmd_from_u(command.u)


@dataclass(frozen=True, slots=True)
class HeldCommand:
    """A command and when it arrived (monotonic ns)."""

    command: FlightCommand
    received_ns: int


class CommandSlot:
    """The latest command, and whether it is still fresh.

    A command is stale once it is older than ``timeout_ns`` by either clock:
    its ``stamp_ns`` against the wall clock (``now_wall_ns``), or its arrival
    against the monotonic clock (``now_mono_ns``), whichever is older. A
    command whose stamp is older than the one held arrived out of order and is
    dropped.

    Args:
        timeout_ns: the fleet's ``control.command_timeout_ms``, in ns.
    """

    def __init__(self, timeout_ns: int) -> None:
        if timeout_ns <= 0:
            raise ValueError(f"timeout_ns must be positive, got {timeout_ns}")
        self.timeout_ns = int(timeout_ns)
        self.held: HeldCommand | None = None
        self.out_of_order = 0

    def offer(self, command: FlightCommand, now_mono_ns: int) -> bool:
        """Hold ``command`` unless it is older than the one held; True if held."""
        if self.held is not None and command.stamp_ns < self.held.command.stamp_ns:
            self.out_of_order += 1
            return False
        self.held = HeldCommand(command, int(now_mono_ns))
        return True

    def age_ns(self, held: HeldCommand, now_mono_ns: int, now_wall_ns: int) -> int:
        """The age of ``held``: the older of its stamp age and its time since arrival, ns."""
        return max(now_wall_ns - held.command.stamp_ns, now_mono_ns - held.received_ns)

    def is_fresh(self, held: HeldCommand, now_mono_ns: int, now_wall_ns: int) -> bool:
        """Whether ``held`` is no older than the timeout."""
        return self.age_ns(held, now_mono_ns, now_wall_ns) <= self.timeout_ns

    def current(self, now_mono_ns: int, now_wall_ns: int) -> FlightCommand | None:
        """The command in force, or None when there is none or it is stale."""
        held = self.held
        if held is None or not self.is_fresh(held, now_mono_ns, now_wall_ns):
            return None
        return held.command
