"""The navdata link: start-up sequence and link state, as the SDK runs it.

1. ``starting``: send :data:`~shared.ardrone.NAVDATA_START` (``01 00 00 00``)
   to the drone's navdata port now and every ``start_interval_s`` (1 s) until
   a packet arrives.
2. ``bootstrap``: packets arrive without the demo option (``NAVDATA_BOOTSTRAP``
   set): send ``AT*CONFIG=…,"general:navdata_demo","TRUE"``, again every
   ``config_interval_s`` until demo packets come.
3. ``demo``: the link is up.

In every phase, a packet with the ``COMMAND`` (ACK) bit is answered with
``AT*CTRL=…,5,0`` (``ACK_CONTROL_MODE``), as the SDK's control thread does.
Navdata silent for ``lost_after_s`` (500 ms) makes the link ``lost``: back to
step 1, and a new :attr:`session` (the gateway then restarts its AT sequence
numbers at 1, which every firmware accepts as a reset).

Pure: the caller passes monotonic seconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from shared.ardrone import Config, ControlMode, Ctrl, DroneState, Navdata
from shared.ardrone.at import AtCommand

__all__ = ["LinkPhase", "LinkPoll", "NavdataLink"]

NAVDATA_DEMO_CONFIG = Config("general:navdata_demo", "TRUE")


class LinkPhase(Enum):
    """Where the start-up sequence is."""

    STARTING = "starting"
    BOOTSTRAP = "bootstrap"
    DEMO = "demo"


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
        config_interval_s: resend the navdata_demo CONFIG this often in bootstrap, s.
    """

    def __init__(
        self,
        start_interval_s: float = 1.0,
        lost_after_s: float = 0.5,
        config_interval_s: float = 0.5,
    ) -> None:
        self.start_interval_s = start_interval_s
        self.lost_after_s = lost_after_s
        self.config_interval_s = config_interval_s
        self.phase = LinkPhase.STARTING
        self.session = 0
        self.packets = 0
        self.losses = 0
        self.last_packet: float | None = None
        self._next_start: float | None = None
        self._last_config: float | None = None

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
            self._last_config = None
            lost = True
        send = False
        if self.phase is LinkPhase.STARTING and (
            self._next_start is None or now >= self._next_start
        ):
            send = True
            self._next_start = now + self.start_interval_s
        return LinkPoll(send_start=send, lost=lost)

    def on_navdata(self, navdata: Navdata, now: float) -> list[AtCommand]:
        """A valid packet arrived at ``now``; the AT commands the sequence calls for."""
        self.packets += 1
        self.last_packet = now
        out: list[AtCommand] = []
        bootstrap = navdata.demo is None or bool(navdata.state & DroneState.NAVDATA_BOOTSTRAP)
        if bootstrap:
            self.phase = LinkPhase.BOOTSTRAP
            if self._last_config is None or now - self._last_config >= self.config_interval_s:
                out.append(NAVDATA_DEMO_CONFIG)
                self._last_config = now
        else:
            self.phase = LinkPhase.DEMO
        if navdata.state & DroneState.COMMAND:
            out.append(Ctrl(ControlMode.ACK_CONTROL_MODE, 0))
        return out
