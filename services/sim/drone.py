"""One simulated AR.Drone: its UDP servers and the firmware rules it follows.

A :class:`SimDrone` binds UDP ``at_port`` (5556) and ``navdata_port`` (5554)
on its own address from the fleet file (``127.0.1.x`` on loopback) and behaves
like the AR.Drone 2.0 firmware as far as any SDK client can tell:

* AT commands: a command whose sequence number is not above the last one
  executed is ignored, except 1, which restarts the count.
* Navdata: any datagram on the navdata port (``01 00 00 00`` from the SDK)
  makes the drone stream navdata to that sender's address and port. Until
  ``AT*CONFIG="general:navdata_demo","TRUE"`` it sends bootstrap packets
  (header + checksum, ``NAVDATA_BOOTSTRAP``); then the demo option, at
  ``navdata_rate_hz`` (15 Hz as the real drone in demo mode).
* ``AT*CONFIG`` sets the ``COMMAND`` (ACK) state bit; ``AT*CTRL=…,5,0`` clears it.
* ``AT*REF`` bit 9 (level): take off from landed, to about
  ``takeoff_altitude_m``; clear: land. Bit 8, on its rising edge, toggles the
  emergency state: motors cut (the drone drops), or, once on the ground,
  back to landed.
* ``AT*PCMD``: flag bit 0 flies the four values, flag 0 hovers. With no AT
  command for ``hover_after_s`` (2 s) the drone hovers whatever the last PCMD.
* ``COM_WATCHDOG`` is set after ``com_watchdog_ms`` without AT commands and
  cleared by the next one (``AT*COMWDG`` included).

No clock inside: the :class:`~services.sim.arena.Arena` passes its simulated
time ``t`` (s) to :meth:`SimDrone.poll` and :meth:`SimDrone.step`.
"""

from __future__ import annotations

import contextlib
import logging
import math
import socket
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from services.sim.dynamics import HOVER, OFF, Setpoint, SimAirframe
from shared.ardrone import (
    Comwdg,
    Config,
    ControlMode,
    Ctrl,
    CtrlState,
    DroneState,
    Ftrim,
    Navdata,
    NavdataDemo,
    Pcmd,
    PcmdMag,
    Ref,
    decode_datagram_lenient,
    encode_navdata,
    make_ctrl_state,
)
from shared.ardrone.at import AtCommand
from shared.fleet import DroneConfig, SimDroneConfig

__all__ = ["FirmwareStats", "Phase", "SimDrone"]

log = logging.getLogger("wingman.sim.drone")

_EPS = 1e-9
#: Bits a running AR.Drone 2.0 always reports (threads on, PIC version OK).
ALWAYS_ON = (
    DroneState.PIC_VERSION
    | DroneState.ATCODEC_THREAD_ON
    | DroneState.NAVDATA_THREAD_ON
    | DroneState.VIDEO_THREAD_ON
    | DroneState.ACQ_THREAD_ON
)
#: Take-off ends within this of ``takeoff_altitude_m``, m.
TAKEOFF_TOLERANCE_M = 0.05
#: Take-off ends after this long even short of the altitude, s.
TAKEOFF_TIMEOUT_S = 10.0
#: Altitude gain of the take-off climb, 1/s.
TAKEOFF_GAIN = 1.2
#: Most datagrams read from one socket per poll.
MAX_READS = 256


class Phase(Enum):
    """The firmware's flight phase."""

    LANDED = "landed"
    TAKING_OFF = "taking_off"
    FLYING = "flying"
    LANDING = "landing"
    EMERGENCY = "emergency"


@dataclass
class FirmwareStats:
    """Counters of what the drone received and did."""

    at_datagrams: int = 0
    commands: int = 0
    ignored_seq: int = 0
    bad_commands: int = 0
    unknown_commands: int = 0
    progressive_pcmds: int = 0
    hover_pcmds: int = 0
    refs: int = 0
    ftrims: int = 0
    configs: int = 0
    comwdgs: int = 0
    emergency_toggles: int = 0
    sequence_resets: int = 0
    start_packets: int = 0
    navdata_sent: int = 0
    send_errors: int = 0


def _parse_float(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


class SimDrone:
    """One simulated AR.Drone 2.0.

    Args:
        drone: its fleet entry (address, ports, start pose).
        params: its ``sim`` parameters (``Fleet.sim.for_drone(id)``).
        rng: its random source (drift, noise).
    """

    def __init__(
        self, drone: DroneConfig, params: SimDroneConfig, rng: np.random.Generator
    ) -> None:
        self.id = drone.id
        self.address = drone.address
        self.at_port = drone.at_port
        self.navdata_port = drone.navdata_port
        self.firmware = params.firmware
        self.airframe = SimAirframe(
            params.dynamics, rng, drone.start.position, math.radians(drone.start.yaw_deg)
        )
        self.stats = FirmwareStats()
        self.phase = Phase.LANDED
        self.battery_pct = float(self.firmware.battery_start_pct)
        self.demo = False
        self.command_ack = False
        self.com_watchdog = False
        self.client: tuple[str, int] | None = None
        self.last_seq = 0
        self.navdata_seq = 0
        self._at_sock: socket.socket | None = None
        self._nav_sock: socket.socket | None = None
        self._ref_fly = False
        self._ref_emergency = False
        self._pcmd: Pcmd | PcmdMag | None = None
        self._flown: tuple[Pcmd | PcmdMag | None, Setpoint] = (None, HOVER)
        self._last_at_t = 0.0
        self._takeoff_t = 0.0
        self._next_navdata_t = 0.0
        self._t = 0.0
        #: on_pcmd(drone id, progressive, simulated time s): called when an executed
        #: PCMD's progressive flag differs from the last one's (and for the first).
        self.on_pcmd: Callable[[str, bool, float], None] | None = None

    # ------------------------------------------------------------------ sockets

    def open(self) -> None:
        """Bind the AT and navdata ports on the drone's address.

        Raises:
            OSError: a port is taken or the address is not local.
        """
        socks: list[socket.socket] = []
        try:
            for port in (self.at_port, self.navdata_port):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(sock)
                sock.bind((self.address, port))
                sock.setblocking(False)
        except OSError:
            for sock in socks:
                sock.close()
            raise
        self._at_sock, self._nav_sock = socks

    def close(self) -> None:
        """Close both sockets (idempotent)."""
        for sock in (self._at_sock, self._nav_sock):
            if sock is not None:
                sock.close()
        self._at_sock = self._nav_sock = None

    def sockets(self) -> tuple[socket.socket, socket.socket]:
        """The open (AT, navdata) sockets, for a caller that waits on many drones at once.

        Raises:
            RuntimeError: the drone is not open.
        """
        if self._at_sock is None or self._nav_sock is None:
            raise RuntimeError(f"{self.id} is not open")
        return self._at_sock, self._nav_sock

    def poll(self, t: float) -> None:
        """Read every datagram waiting on both ports and act on it, at time ``t`` s."""
        self.read_navdata_port(t)
        self.read_at_port(t)

    def read_navdata_port(self, t: float) -> None:
        """Act on every datagram waiting on the navdata port, at time ``t`` s."""
        self._t = t
        if self._nav_sock is None:
            return
        for _ in range(MAX_READS):
            try:
                _, sender = self._nav_sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue
            self.handle_navdata_request(sender, t)

    def read_at_port(self, t: float) -> None:
        """Execute every datagram waiting on the AT port, at time ``t`` s."""
        self._t = t
        if self._at_sock is None:
            return
        for _ in range(MAX_READS):
            try:
                data, _ = self._at_sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue
            self.handle_at(data, t)

    # ------------------------------------------------------------------ input

    def handle_navdata_request(self, sender: tuple[str, int], t: float) -> None:
        """A datagram reached the navdata port: stream navdata to ``sender``."""
        self.stats.start_packets += 1
        if sender != self.client:
            self.client = (str(sender[0]), int(sender[1]))
            self._next_navdata_t = t

    def handle_at(self, data: bytes, t: float) -> None:
        """Execute one AT datagram received at time ``t`` s."""
        self._t = t
        self.stats.at_datagrams += 1
        commands, errors = decode_datagram_lenient(data)
        self.stats.bad_commands += len(errors)
        for seq, command in commands:
            if seq == 1:
                if self.last_seq > 1:
                    self.stats.sequence_resets += 1
                self.last_seq = 1
            elif seq <= self.last_seq:
                self.stats.ignored_seq += 1
                continue
            else:
                self.last_seq = seq
            self.stats.commands += 1
            self._last_at_t = t
            self.com_watchdog = False
            self._execute(command)

    def _execute(self, command: AtCommand) -> None:
        if isinstance(command, Ref):
            self.stats.refs += 1
            self._ref_fly = command.takeoff
            if command.emergency and not self._ref_emergency:
                self._toggle_emergency()
            self._ref_emergency = command.emergency
        elif isinstance(command, Pcmd | PcmdMag):
            before, self._pcmd = self._pcmd, command
            if (before is None or before.progressive != command.progressive) and self.on_pcmd:
                self.on_pcmd(self.id, command.progressive, self._t)
            if command.progressive:
                self.stats.progressive_pcmds += 1
            else:
                self.stats.hover_pcmds += 1
        elif isinstance(command, Ftrim):
            self.stats.ftrims += 1
        elif isinstance(command, Config):
            self.stats.configs += 1
            self.command_ack = True
            self._configure(command.key, command.value)
        elif isinstance(command, Ctrl):
            if command.mode == ControlMode.ACK_CONTROL_MODE:
                self.command_ack = False
        elif isinstance(command, Comwdg):
            self.stats.comwdgs += 1
        else:
            self.stats.unknown_commands += 1

    def _configure(self, key: str, value: str) -> None:
        """The few configuration keys the simulator honours; the rest are ignored."""
        dynamics = self.airframe.params
        number = _parse_float(value)
        if key == "general:navdata_demo":
            self.demo = value.strip().upper() == "TRUE"
        elif key == "control:euler_angle_max" and number is not None and 0 < number <= 0.52:
            self.airframe.params = dynamics.model_copy(update={"euler_angle_max_rad": number})
        elif key == "control:control_vz_max" and number is not None and number > 0:
            self.airframe.params = dynamics.model_copy(update={"vz_max_m_s": number / 1000.0})
        elif key == "control:control_yaw" and number is not None and number > 0:
            self.airframe.params = dynamics.model_copy(
                update={"yaw_rate_max_deg_s": math.degrees(number)}
            )

    def _toggle_emergency(self) -> None:
        if self.phase is not Phase.EMERGENCY:
            self.stats.emergency_toggles += 1
            self.phase = Phase.EMERGENCY
            log.info("%s: emergency, motors cut", self.id)
        elif self.airframe.on_ground:
            self.stats.emergency_toggles += 1
            self.phase = Phase.LANDED
            log.info("%s: emergency reset", self.id)

    # ------------------------------------------------------------------ stepping

    @property
    def silent_s(self) -> float:
        """Seconds since the last AT command was executed."""
        return self._t - self._last_at_t

    @property
    def low_battery(self) -> bool:
        """Whether VBAT_LOW is reported."""
        return self.battery_pct < self.firmware.battery_low_pct

    @property
    def moving(self) -> bool:
        """Whether a progressive PCMD is being flown (not hovering)."""
        return (
            self.phase is Phase.FLYING
            and self._pcmd is not None
            and self._pcmd.progressive
            and self.silent_s <= self.firmware.hover_after_s
        )

    def _update_phase(self) -> None:
        if self.phase is Phase.FLYING and self._ref_fly and self.battery_pct > 0.0:
            return  # the common case, on every step of every drone
        altitude = self.airframe.altitude
        target = self.airframe.params.takeoff_altitude_m
        if self.phase is Phase.LANDED:
            if self._ref_fly and not self.low_battery:
                self.phase = Phase.TAKING_OFF
                self._takeoff_t = self._t
        elif self.phase is Phase.TAKING_OFF:
            if not self._ref_fly:
                self.phase = Phase.LANDING
            elif (
                altitude >= target - TAKEOFF_TOLERANCE_M
                or self._t - self._takeoff_t > TAKEOFF_TIMEOUT_S
            ):
                self.phase = Phase.FLYING
        elif self.phase is Phase.FLYING:
            if not self._ref_fly or self.battery_pct <= 0.0:
                self.phase = Phase.LANDING
        elif self.phase is Phase.LANDING:
            if self._ref_fly and self.battery_pct > 0.0 and not self.low_battery:
                self.phase = Phase.TAKING_OFF
                self._takeoff_t = self._t
            elif self.airframe.on_ground:
                self.phase = Phase.LANDED

    def setpoint(self) -> Setpoint:
        """What the firmware asks of the airframe in the current phase."""
        dynamics = self.airframe.params
        if self.phase is Phase.TAKING_OFF:
            error = dynamics.takeoff_altitude_m - self.airframe.altitude
            climb = max(
                -dynamics.takeoff_climb_m_s, min(dynamics.takeoff_climb_m_s, TAKEOFF_GAIN * error)
            )
            return Setpoint(motors=True, climb_m_s=climb)
        if self.phase is Phase.LANDING:
            return Setpoint(motors=True, climb_m_s=-dynamics.landing_speed_m_s)
        if self.phase is Phase.FLYING:
            pcmd = self._pcmd
            if self.moving and pcmd is not None:
                if pcmd is not self._flown[0]:  # one Setpoint per PCMD, not one per step
                    self._flown = (
                        pcmd,
                        Setpoint(True, True, pcmd.roll, pcmd.pitch, pcmd.gaz, pcmd.yaw),
                    )
                return self._flown[1]
            return HOVER
        return OFF

    def step(self, t: float, dt: float) -> None:
        """Advance the firmware and the airframe from ``t`` by ``dt`` s; send navdata if due."""
        self._t = t
        if self.silent_s > self.firmware.com_watchdog_ms / 1000.0:
            self.com_watchdog = True
        self._update_phase()
        setpoint = self.setpoint()
        self.airframe.step(dt, setpoint)
        if setpoint.motors and self.firmware.battery_drain_pct_per_min > 0:
            drain = self.firmware.battery_drain_pct_per_min / 60.0 * dt
            self.battery_pct = max(0.0, self.battery_pct - drain)
        self._t = t + dt
        self._update_phase()
        if self.client is not None and self._t + _EPS >= self._next_navdata_t:
            self._send_navdata()
            period = 1.0 / self.firmware.navdata_rate_hz
            self._next_navdata_t += period
            if self._next_navdata_t < self._t:
                self._next_navdata_t = self._t + period

    # ------------------------------------------------------------------ output

    def ctrl_major(self) -> CtrlState:
        """The major control state navdata reports."""
        if self.phase is Phase.LANDED:
            return CtrlState.LANDED
        if self.phase is Phase.TAKING_OFF:
            return CtrlState.TRANS_TAKEOFF
        if self.phase is Phase.LANDING:
            return CtrlState.TRANS_LANDING
        if self.phase is Phase.FLYING:
            return CtrlState.FLYING if self.moving else CtrlState.HOVERING
        return CtrlState.DEFAULT

    def drone_state(self) -> DroneState:
        """The state word navdata reports now."""
        state = ALWAYS_ON
        if self.phase in (Phase.TAKING_OFF, Phase.FLYING, Phase.LANDING):
            state |= DroneState.FLY | DroneState.ALTITUDE
        if self.phase is Phase.EMERGENCY:
            state |= DroneState.EMERGENCY
        state |= DroneState.NAVDATA_DEMO if self.demo else DroneState.NAVDATA_BOOTSTRAP
        if self.command_ack:
            state |= DroneState.COMMAND
        if self.com_watchdog:
            state |= DroneState.COM_WATCHDOG
        if self.silent_s > self.firmware.hover_after_s:
            state |= DroneState.COM_LOST
        if self.low_battery:
            state |= DroneState.VBAT_LOW
        return DroneState(state)

    def navdata(self) -> Navdata:
        """The packet the drone would send now (bootstrap until demo is configured).

        Demo fields use the AR.Drone's own signs: ``theta`` > 0 nose up, ``phi``
        > 0 right side down, ``psi`` > 0 clockwise, ``vx`` forward, ``vy`` right,
        ``vz`` down (mm/s); ``psi`` is minus the true world yaw.
        """
        state = self.drone_state()
        if not self.demo:
            return Navdata(state=state, sequence=self.navdata_seq)
        air = self.airframe
        forward, left, up = air.body_velocity()
        demo = NavdataDemo(
            ctrl_state=make_ctrl_state(self.ctrl_major()),
            vbat_flying_percentage=round(self.battery_pct),
            theta=-math.degrees(air.state.pitch) * 1000.0,
            phi=math.degrees(air.state.roll) * 1000.0,
            psi=-math.degrees(air.state.yaw) * 1000.0,
            altitude=round(air.altitude * 1000.0),
            vx=forward * 1000.0,
            vy=-left * 1000.0,
            vz=-up * 1000.0,
        )
        return Navdata(state=state, sequence=self.navdata_seq, demo=demo)

    def _send_navdata(self) -> None:
        self.navdata_seq = (self.navdata_seq + 1) & 0xFFFFFFFF
        packet = encode_navdata(self.navdata())
        if self._nav_sock is None or self.client is None:
            return
        try:
            self._nav_sock.sendto(packet, self.client)
            self.stats.navdata_sent += 1
        except OSError:
            self.stats.send_errors += 1

    def __repr__(self) -> str:
        return f"SimDrone({self.id!r}, {self.address}, {self.phase.value})"


def close_all(drones: list[SimDrone]) -> None:
    """Close every drone's sockets, ignoring errors."""
    for drone in drones:
        with contextlib.suppress(OSError):
            drone.close()
