"""The drone's configuration, sent on every link-up and each key acknowledged.

Whatever state the drone is in (just booted and in bootstrap mode, already
sending demo navdata, or left in full-navdata mode by another client), the
gateway configures it again at every new link session, as the SDK's
``ardrone_tool`` does, one key at a time:

1. ``custom:session_id``, ``custom:profile_id``, ``custom:application_id``:
   the AR.Drone 2.0 multiconfiguration. Wingman's own session, profile and
   application ids (:data:`WINGMAN_IDS`) make the drone keep Wingman's user
   settings (the tilt, climb and yaw limits are ``CAT_USER`` keys) apart from
   those of FreeFlight or any other application.
2. ``general:navdata_demo`` = ``TRUE``: demo navdata (15 Hz, the demo option).
3. The fleet file's flight limits (:func:`drone_settings`): ``control:altitude_max``
   (mm), ``control:euler_angle_max`` (rad), ``control:control_vz_max`` (mm/s),
   ``control:control_yaw`` (rad/s), ``control:outdoor``,
   ``control:flight_without_shell``.

Every ``AT*CONFIG`` goes out behind an ``AT*CONFIG_IDS`` with those ids (a
multiconfig drone ignores a CONFIG whose ids are not its current ones). A key
is done once navdata shows the command-ACK bit (``DroneState.COMMAND``), the
gateway has answered it with ``AT*CTRL=…,5,0`` and navdata shows the bit
clear again; only then does the next key go out. An ACK bit already set when
the sequence starts is cleared first, so a stale ACK never passes for ours.

A key not acknowledged within ``retry_s`` is sent again; after ``max_tries``
tries the configuration is ``failed`` (reported in telemetry; the session
refuses take-off) and the gateway goes on trying, so a late ACK still ends it
``ok``. Once done, a stray ACK bit (another client's CONFIG) is still cleared.

Pure: the caller passes monotonic seconds and the navdata state words.
"""

from __future__ import annotations

import logging
import math
import zlib
from enum import Enum

from shared.airframe import Airframe
from shared.ardrone import Config, ConfigIds, ControlMode, Ctrl, DroneState
from shared.ardrone.at import AtCommand
from shared.fleet import FlightLimits
from shared.models.telemetry import ConfigState

__all__ = [
    "WINGMAN_IDS",
    "ConfigState",
    "DroneConfiguration",
    "drone_settings",
    "multiconfig_id",
]

log = logging.getLogger("wingman.gateway.configuration")

ACK = Ctrl(ControlMode.ACK_CONTROL_MODE, 0)


def multiconfig_id(name: str) -> str:
    """A multiconfig id: 8 lower-case hex digits (the CRC-32 of ``name``, as the SDK
    derives its application id from the application's name)."""
    return f"{zlib.crc32(name.encode('utf-8')) & 0xFFFFFFFF:08x}"


WINGMAN_IDS = ConfigIds(
    session_id=multiconfig_id("wingman session"),
    user_id=multiconfig_id("wingman profile"),
    application_id=multiconfig_id("wingman"),
)
"""The session, profile and application ids every gateway configures."""


def drone_settings(limits: FlightLimits, airframe: Airframe) -> list[Config]:
    """The keys after the ids, in the order sent: demo navdata, then the limits.

    ``airframe`` is the drone's (:meth:`shared.fleet.Fleet.airframe`): its tilt,
    climb and yaw-rate limits are the ones configured, so the law and the guards
    assume what the drone flies.
    """
    return [
        Config.of("general:navdata_demo", True),
        Config.of("control:altitude_max", round(limits.altitude_max_m * 1000.0)),
        Config.of("control:euler_angle_max", round(airframe.euler_angle_max_rad, 6)),
        Config.of("control:control_vz_max", round(airframe.vz_max_m_s * 1000.0, 3)),
        Config.of("control:control_yaw", round(math.radians(airframe.yaw_rate_max_deg_s), 6)),
        Config.of("control:outdoor", limits.outdoor),
        Config.of("control:flight_without_shell", limits.hull == "outdoor"),
    ]


def _id_settings(ids: ConfigIds) -> list[Config]:
    return [
        Config("custom:session_id", ids.session_id),
        Config("custom:profile_id", ids.user_id),
        Config("custom:application_id", ids.application_id),
    ]


class _Step(Enum):
    CLEAR = "clear"
    """Waiting for an ACK bit we did not ask for to clear before sending."""
    SENT = "sent"
    """The key is out; waiting for the ACK bit."""
    ACKED = "acked"
    """CTRL 5 is out; waiting for the ACK bit to clear."""


class DroneConfiguration:
    """The configuration sequence of one drone.

    Args:
        settings: the keys after the multiconfig ids (:func:`drone_settings`).
        ids: the multiconfig ids sent before every key.
        retry_s: send a key (or CTRL 5) again if not answered within this, s.
        max_tries: tries of one key before the configuration is ``failed``.
    """

    def __init__(
        self,
        settings: list[Config],
        ids: ConfigIds = WINGMAN_IDS,
        *,
        retry_s: float = 0.5,
        max_tries: int = 5,
    ) -> None:
        self.ids = ids
        self.keys: list[Config] = [*_id_settings(ids), *settings]
        self.retry_s = retry_s
        self.max_tries = max_tries
        self.state: ConfigState = "pending"
        self.failures = 0
        self._index = 0
        self._step = _Step.CLEAR
        self._tries = 0
        self._sent_at: float | None = None
        self.restart()

    @property
    def done(self) -> bool:
        """Whether every key is acknowledged."""
        return self._index >= len(self.keys)

    @property
    def key(self) -> str | None:
        """The key being configured (or that failed), None once done."""
        return None if self.done else self.keys[self._index].key

    def restart(self) -> None:
        """Start again from the first key (a new link session)."""
        self.state = "pending"
        self._index = 0
        self._step = _Step.CLEAR
        self._tries = 0
        self._sent_at = None

    def on_navdata(self, state: DroneState, now: float) -> list[AtCommand]:
        """A navdata packet with ``state`` arrived at ``now`` (s); the commands to send."""
        ack = bool(state & DroneState.COMMAND)
        if self.done:
            return [ACK] if ack else []
        if self._step is _Step.CLEAR:
            if ack:
                return self._resend_ack(now)
            return self._send_key(now)
        if self._step is _Step.SENT:
            if ack:
                self._step = _Step.ACKED
                self._sent_at = now
                return [ACK]
            if self._sent_at is not None and now - self._sent_at < self.retry_s:
                return []
            if self._tries >= self.max_tries and self.state == "pending":
                self.state = "failed"
                self.failures += 1
                log.error(
                    "%s not acknowledged after %d tries; take-off refused until it is",
                    self.key,
                    self._tries,
                )
            return self._send_key(now)
        # ACKED
        if ack:
            return self._resend_ack(now)
        self._index += 1
        self._tries = 0
        if self.done:
            self.state = "ok"
            log.info("drone configured: %d keys acknowledged", len(self.keys))
            return []
        return self._send_key(now)

    def _send_key(self, now: float) -> list[AtCommand]:
        self._step = _Step.SENT
        self._tries += 1
        self._sent_at = now
        return [self.ids, self.keys[self._index]]

    def _resend_ack(self, now: float) -> list[AtCommand]:
        if self._sent_at is not None and now - self._sent_at < self.retry_s:
            return []
        self._sent_at = now
        return [ACK]
