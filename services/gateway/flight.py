"""The AT*REF state a gateway holds, and the one-shot commands it owes the drone.

Like the SDK (and node-ar-drone), the gateway repeats ``AT*REF`` with every
command batch (every 30 ms): bit 9 held set flies, held clear lands. Modes:

* ``takeoff``: hold bit 9; first send ``AT*FTRIM`` if navdata says the drone
  is landed (flat trim is only valid on the ground).
* ``land``: clear bit 9.
* ``emergency``: clear bit 9 and, unless navdata already reports
  ``EMERGENCY``, toggle the emergency state: one REF with bit 8 set, then
  bit 8 clear again (the firmware acts on the rising edge).
* ``reset``: clear bit 9; toggle bit 8 once navdata reports ``EMERGENCY``.

A toggle not confirmed by navdata is retried after ``toggle_retry_s``, at most
``max_toggles`` times per command. Whenever navdata reports ``EMERGENCY`` the
takeoff bit is cleared, so a later reset leaves the drone landed.

Until the first navdata packet, and as long as no takeoff/land/emergency/reset
command came, no REF is sent at all; the first navdata adopts the drone's
``FLY`` bit, so a restarted gateway does not land a flying drone.

``AT*COMWDG`` is owed whenever navdata reports ``COM_WATCHDOG``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from shared.ardrone import Comwdg, DroneState, Ftrim, Ref
from shared.ardrone.at import AtCommand
from shared.models import FlightMode

__all__ = ["Flight", "FlightStats"]

log = logging.getLogger("wingman.gateway.flight")


@dataclass
class FlightStats:
    """What the REF logic did."""

    ftrims: int = 0
    emergency_toggles: int = 0
    comwdgs: int = 0


class Flight:
    """The takeoff/emergency bits and owed one-shots of one drone session.

    Args:
        toggle_retry_s: retry an unconfirmed emergency toggle after this long, s.
        max_toggles: at most this many toggles per emergency/reset command.
    """

    def __init__(self, toggle_retry_s: float = 1.0, max_toggles: int = 3) -> None:
        self.toggle_retry_s = toggle_retry_s
        self.max_toggles = max_toggles
        self.takeoff: bool | None = None
        """The held bit 9: True fly, False land, None not known yet (no REF sent)."""
        self.flying: bool | None = None
        self.emergency: bool | None = None
        self.stats = FlightStats()
        self._goal: bool | None = None
        self._toggles = 0
        self._toggled_at: float | None = None
        self._navdata_since_toggle = False
        self._pending_bit = False

    # ------------------------------------------------------------------ input

    def on_mode(self, mode: FlightMode, now: float) -> list[AtCommand]:
        """A fresh command of ``mode`` arrived at ``now`` (s); the one-shots to send first."""
        out: list[AtCommand] = []
        if mode == "takeoff":
            if self.flying is False and not self.emergency:
                out.append(Ftrim())
                self.stats.ftrims += 1
            self.takeoff = True
            self._goal = None
        elif mode == "land":
            self.takeoff = False
        elif mode in ("emergency", "reset"):
            self.takeoff = False
            goal = mode == "emergency"
            if self._goal is not goal:
                self._goal = goal
                self._toggles = 0
                self._toggled_at = None
            self._maybe_toggle(now)
        return out

    def on_state(self, state: DroneState, now: float) -> list[AtCommand]:
        """A navdata packet with ``state`` arrived at ``now`` (s); the one-shots it calls for."""
        self.flying = bool(state & DroneState.FLY)
        self.emergency = bool(state & DroneState.EMERGENCY)
        if self.takeoff is None:
            self.takeoff = self.flying
        if self.emergency:
            self.takeoff = False
        if self._toggled_at is not None and now - self._toggled_at >= self.toggle_retry_s:
            self._navdata_since_toggle = True
        if self._goal is not None and self.emergency is self._goal:
            self._goal = None
            self._toggled_at = None
        self._maybe_toggle(now)
        out: list[AtCommand] = []
        if state & DroneState.COM_WATCHDOG:
            out.append(Comwdg())
            self.stats.comwdgs += 1
        return out

    def _maybe_toggle(self, now: float) -> None:
        goal = self._goal
        if goal is None or self._toggles >= self.max_toggles:
            return
        if self.emergency is goal:
            self._goal = None
            return
        if self.emergency is None and not goal:
            return  # reset: wait for navdata to say EMERGENCY
        if self._toggled_at is not None and not self._navdata_since_toggle:
            return  # the last toggle is not yet confirmed or refuted
        self._pending_bit = True
        self._toggles += 1
        self._toggled_at = now
        self._navdata_since_toggle = False
        self.stats.emergency_toggles += 1
        log.info("toggling emergency (goal %s, attempt %d)", goal, self._toggles)

    # ------------------------------------------------------------------ output

    def ref(self) -> Ref | None:
        """The REF to send in this batch, or None before the state is known.

        A pending emergency toggle goes out here once (bit 8 set); the next
        batches carry bit 8 clear.
        """
        bit = self._pending_bit
        self._pending_bit = False
        if self.takeoff is None and not bit:
            return None
        return Ref(takeoff=bool(self.takeoff), emergency=bit)
