"""The navdata link: start-up and link state, as the SDK runs it.

1. ``starting``: send :data:`~shared.ardrone.NAVDATA_START` (``01 00 00 00``)
   to the drone's navdata port now and every ``start_interval_s`` (1 s) until
   a packet arrives.
2. Packets arrive: the link is up, in the drone's navdata mode of the moment:
   ``bootstrap`` (``NAVDATA_BOOTSTRAP`` set, no options), ``demo``
   (``NAVDATA_DEMO`` set) or ``full`` (neither: every option, the demo one
   included, at 200 Hz). Whatever the mode, the session then configures the
   drone (:mod:`~services.gateway.configuration`), navdata_demo included.

Navdata silent for ``lost_after_s`` (500 ms) makes the link ``lost``: back to
step 1, and a new :attr:`session` (the gateway then restarts its AT sequence
numbers at 1, which every firmware accepts as a reset).

Pure: the caller passes monotonic seconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from shared.ardrone import DroneState, Navdata

__all__ = ["LinkPhase", "LinkPoll", "NavdataLink"]


class LinkPhase(Enum):
    """Where the start-up sequence is."""

    STARTING = "starting"
    BOOTSTRAP = "bootstrap"
    DEMO = "demo"
    FULL = "full"


@dataclass(frozen=True, slots=True)
class LinkPoll:
    """What a poll of the link calls for.

    Attributes:
        send_start: send the start packet to the navdata port now.
        lost: the link was lost at this poll (navdata silent too long).
    """

    send_start: bool = False
    lost: bool = False


class NavdataLink:
    """The start-up state machine of one drone's navdata stream.

    Args:
        start_interval_s: resend the start packet this often while starting, s.
        lost_after_s: navdata silent this long means the link is lost, s.
    """

    def __init__(self, start_interval_s: float = 1.0, lost_after_s: float = 0.5) -> None:
        self.start_interval_s = start_interval_s
        self.lost_after_s = lost_after_s
        self.phase = LinkPhase.STARTING
        self.session = 0
        self.packets = 0
        self.losses = 0
        self.last_packet: float | None = None
        self._next_start: float | None = None

    @property
    def up(self) -> bool:
        """Whether navdata is flowing (bootstrap or demo)."""
        return self.phase is not LinkPhase.STARTING

    def poll(self, now: float) -> LinkPoll:
        """Check timers at ``now`` (monotonic s)."""
        lost = False
        if (
            self.phase is not LinkPhase.STARTING
            and self.last_packet is not None
            and now - self.last_packet > self.lost_after_s
        ):
            self.phase = LinkPhase.STARTING
            self.session += 1
            self.losses += 1
            self._next_start = None
            lost = True
        send = False
        if self.phase is LinkPhase.STARTING and (
            self._next_start is None or now >= self._next_start
        ):
            send = True
            self._next_start = now + self.start_interval_s
        return LinkPoll(send_start=send, lost=lost)

    def on_navdata(self, navdata: Navdata, now: float) -> None:
        """A valid packet arrived at ``now``: the link is up, in the packet's navdata mode."""
        self.packets += 1
        self.last_packet = now
        if navdata.demo is None or navdata.state & DroneState.NAVDATA_BOOTSTRAP:
            self.phase = LinkPhase.BOOTSTRAP
        elif navdata.state & DroneState.NAVDATA_DEMO:
            self.phase = LinkPhase.DEMO
        else:
            self.phase = LinkPhase.FULL
