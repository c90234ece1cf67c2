"""The controller of one drone: poses in, FlightCommands and FormationStatus out.

Subscriptions (all through one Zenoh session):

* ``wingman/mocap/frame`` - every body of each mocap frame: the slave's own
  pose, its master's, and every other body's for the separation guard (one
  message per frame, so the own and the master pose arrive together and are
  decoded at once);
* ``wingman/drones/{id}/telemetry`` - whether the drone is flying;
* ``wingman/drones/*/formation/status`` - the master drone's state, if the
  master is a drone (a holding master makes its slaves hold);
* ``wingman/formations/{id}`` - the assignment (see :mod:`.assignment`).

Publications: ``wingman/drones/{id}/cmd`` (``FlightCommand``, source
``controller``) and ``wingman/drones/{id}/formation/status``.

A command is computed in the frame callback itself, the moment a new mocap
frame holding both the own and the master pose is in, at most
``control_rate_hz`` times a second (:class:`~.pacing.Pacer`); it carries that
frame's ``frame_seq``. Poses of two different frames are never paired: a frame
without one of the two (an occluded body) gives no command, and the failsafes
take over once the missing pose is older than ``stale_after_ms``. A 20 ms
timer evaluates the failsafes when poses stop coming, keeps hover and land
commands going at the control rate and publishes the status at least every
200 ms. With no assignment the controller is idle and sends no command.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

import numpy as np

from services.controller.assignment import AssignmentStore
from services.controller.board import PoseBoard
from services.controller.guards import GuardModel, geofence_breach, separation_conflict
from services.controller.pacing import CommandRate, Pacer
from services.controller.safety import (
    FRAME_RESTART,
    MASTER_STATUS_TIMEOUT_NS,
    DroneView,
    PoseWatch,
    SafetyMonitor,
    Verdict,
)
from services.controller.tracker import FormationTracker, TrackResult
from shared.bus import Bus
from shared.errors import GeometryError
from shared.fleet import Fleet
from shared.models import (
    BodyPose,
    FlightCommand,
    FlightMode,
    FormationAssignment,
    FormationState,
    FormationStatus,
    MocapFrame,
    Telemetry,
)

log = logging.getLogger("wingman.controller")

#: How often the timer looks at the failsafes, s.
TIMER_S = 0.02
#: The status goes out at least this often, ns.
STATUS_EVERY_NS = 200_000_000
#: While tracking, the status goes out with a command at most this often unless its
#: revision, reason or convergence changes (then at once; a change of state always
#: goes out, as every status of another state does): 10 Hz, the live view's rate,
#: instead of every command (at 50 drones and 30 Hz, 1,500 statuses a second that
#: the API and the recorder each took in, at ~40 µs a sample).
TRACKING_STATUS_EVERY_NS = 100_000_000

Clock = Callable[[], int]


def _finite_u(u: object) -> tuple[float, float, float, float]:
    """The law's command as four floats, each clipped to [-1, 1]; refuses NaN and inf."""
    ux, uy, uz, uyaw = np.asarray(u, dtype=np.float64).reshape(4).tolist()
    if not (math.isfinite(ux) and math.isfinite(uy) and math.isfinite(uz) and math.isfinite(uyaw)):
        raise GeometryError(f"non-finite command {(ux, uy, uz, uyaw)}")
    return (
        min(1.0, max(-1.0, ux)),
        min(1.0, max(-1.0, uy)),
        min(1.0, max(-1.0, uz)),
        min(1.0, max(-1.0, uyaw)),
    )


class Controller:
    """One drone's formation controller.

    Args:
        bus: the open session.
        fleet: the fleet file.
        drone: the slave's id.
        clock_ns: monotonic clock for ages and pacing (injected in tests).
        wall_ns: the wall clock for message stamps.
    """

    def __init__(
        self,
        bus: Bus,
        fleet: Fleet,
        drone: str,
        *,
        clock_ns: Clock = time.monotonic_ns,
        wall_ns: Clock = time.time_ns,
        board: PoseBoard | None = None,
    ) -> None:
        self.bus = bus
        self.fleet = fleet
        self.config = fleet.drone(drone)
        self.airframe = fleet.airframe(drone)
        self.id = self.config.id
        self.control = fleet.control
        self._clock = clock_ns
        self._wall = wall_ns
        self._drones = {d.id for d in fleet.drones}
        self._lock = threading.RLock()

        c = self.control
        self._safety = SafetyMonitor(
            stale_after_ns=int(c.stale_after_ms * 1e6), land_after_ns=int(c.land_after_s * 1e9)
        )
        self._pacer = Pacer(c.control_rate_hz)
        self._guard = GuardModel(self.airframe, control_period_s=1.0 / c.control_rate_hz)
        self.assignments = AssignmentStore(self.id, on_change=self._assignment_changed)

        #: every body's latest pose; shared by the controllers of one process
        self._board = board if board is not None else PoseBoard()
        self._rate = CommandRate(c.control_rate_hz)
        self._lagging = False
        self._own = PoseWatch(self.id, self._clock())
        self._master: PoseWatch | None = None
        self._drone: DroneView | None = None
        self._master_status: tuple[FormationState, int] | None = None
        #: The master drone's status key (None: idle, or the master is not a drone).
        self.master_status_key: str | None = None
        self._assignment: FormationAssignment | None = None
        self._tracker: FormationTracker | None = None
        self._computed_frame = -1
        self._last_result: TrackResult | None = None

        self._cmd_seq = 0
        self._last_status_ns: int | None = None
        #: (revision, reason, converged) of the last status sent while tracking
        self._last_status_news: tuple[int, str, bool] | None = None
        self._last_verdict: Verdict | None = None
        self._pending_change = False

        #: counters, for logs and tests
        self.geometry_errors = 0
        self.commands_sent = 0

        self._cmd_pub = bus.publisher(bus.keys.command(self.id))
        self._status_pub = bus.publisher(bus.keys.formation_status(self.id))

    # ----------------------------------------------------------- lifecycle

    def start(self) -> None:
        """Subscribe to the drone's telemetry and fetch its assignment. Frames, the
        master's status and the timer come from the process's
        :class:`~services.controller.group.ControllerGroup`."""
        self.bus.subscribe(self.bus.keys.telemetry(self.id), Telemetry, self.on_telemetry)
        self.assignments.start(self.bus)

    def stop(self) -> None:
        """Stop the assignment subscription."""
        self.assignments.stop()

    # ----------------------------------------------------------- inputs

    def on_frame(self, frame: MocapFrame) -> None:
        """A mocap frame for this controller alone: put it on the board, then
        :meth:`on_board` (a group puts each frame on its board once)."""
        now = self._clock()
        self._board.update(frame, now)
        self.on_board(now)

    def on_board(self, now: int) -> None:
        """A new frame is on the board: with the own or master pose in it, tick.

        While tracking, a frame that brings no command (the pacer is not due) and
        changes no pose's tracked flag changes no verdict either: it is only noted,
        and the evaluation waits for the next paced frame (at 120 Hz mocap and
        30 Hz control, three frames in four). Time-based losses are the timer's,
        every ``TIMER_S``, as before.
        """
        board = self._board
        with self._lock:
            relevant = news = False
            own = board.get(self.id) if self.id in board.frame_bodies else None
            if own is not None:
                pose = own[0]
                relevant = True
                news = pose.tracked != self._own.tracked
                self._own.note(now, pose.tracked, pose.frame_seq, pose.quality)
                if pose.tracked and self._tracker is not None:
                    self._tracker.observe_own(pose)
            master_id = self._assignment.spec.master if self._assignment else None
            if master_id is not None and self._master is not None and master_id != self.id:
                master = board.get(master_id) if master_id in board.frame_bodies else None
                if master is not None:
                    pose = master[0]
                    relevant = True
                    news = news or pose.tracked != self._master.tracked
                    self._master.note(now, pose.tracked, pose.frame_seq, pose.quality)
                    if pose.tracked and self._tracker is not None:
                        try:
                            self._tracker.observe_master(pose)
                        except GeometryError as err:
                            self._count_geometry(err)
            tracking = self._last_verdict is not None and self._last_verdict.action == "track"
            if relevant and (news or not tracking or self._pacer.due(now) or self._pending_change):
                self.tick(frame=True, now=now)

    def on_telemetry(self, t: Telemetry) -> None:
        """The drone's telemetry."""
        if t.drone != self.id:
            return
        with self._lock:
            self._drone = DroneView(
                received_ns=self._clock(),
                link_ok=t.link == "ok",
                flying=t.flying,
                emergency=t.emergency,
            )

    def on_status(self, status: FormationStatus) -> None:
        """A drone's formation status; only the master's is kept."""
        with self._lock:
            if self._assignment is not None and status.drone == self._assignment.spec.master:
                self._master_status = (status.state, self._clock())

    def _assignment_changed(self) -> None:
        with self._lock:
            self._pending_change = True

    # ----------------------------------------------------------- the tick

    def _apply_assignment(self, now: int) -> None:
        """Take a new assignment revision (or its clearing) into force."""
        current = self.assignments.current()
        self._pending_change = False
        if current == self._assignment:
            return
        self._assignment = current
        self._safety.reset()
        self._pacer.reset()
        self._computed_frame = -1
        self._last_result = None
        self._master_status = None
        master_id = current.spec.master if current is not None else None
        self.master_status_key = (
            self.bus.keys.formation_status(master_id) if master_id in self._drones else None
        )
        if current is None:
            self._tracker = None
            self._master = None
            return
        master = current.spec.master
        self._tracker = FormationTracker(
            current.spec,
            self.control,
            self.airframe,
            self.config.segment_axis,
            master_is_drone=master in self._drones,
        )
        self._master = PoseWatch(master, now)
        stored = self._board.get(master)
        if stored is not None:
            pose, received = stored
            self._master.note(received, pose.tracked, pose.frame_seq, pose.quality)

    def _master_state(self, now: int) -> FormationState | None:
        if self._master_status is None:
            return None
        state, received = self._master_status
        if now - received > MASTER_STATUS_TIMEOUT_NS:
            return None
        return state

    def tick(self, *, frame: bool, now: int | None = None) -> None:
        """Evaluate and, if due, publish. ``frame``: called for a new pose."""
        with self._lock:
            now = self._clock() if now is None else now
            if self._pending_change or self.assignments.current() is not self._assignment:
                self._apply_assignment(now)
            a = self._assignment
            verdict = self._safety.evaluate(
                now,
                assigned=a is not None,
                drone=self._drone,
                own=self._own,
                master=self._master,
                master_state=self._master_state(now),
                master_name=a.spec.master if a else "master",
                newest_frame=self._board.latest_frame,
            )
            if a is not None and a.spec.master == self.id:
                verdict = Verdict("holding", "hover", "an assignment to follow itself")
            last = self._last_verdict
            changed = last is None or (verdict.state, verdict.action) != (last.state, last.action)
            if verdict.action != "track" and self._tracker is not None and changed:
                self._tracker.note_hover()
            self._last_verdict = verdict

            if verdict.action == "track":
                if frame:
                    self._track(now)
                elif self._last_result is not None and (changed or self._status_due(now)):
                    # Before an assignment's first result there is nothing to report: a status
                    # now would say |T| = 0. The next frame's status follows within a frame.
                    self._publish_status(now, verdict)
            elif verdict.action in ("hover", "land"):
                mode: FlightMode = "hover" if verdict.action == "hover" else "land"
                if changed or self._pacer.ready(now):
                    own = self._board.get(self.id)
                    seq = own[0].frame_seq if (frame and own) else None
                    self._publish_command(now, mode, (0.0, 0.0, 0.0, 0.0), seq)
                    self._publish_status(now, verdict, frame_seq=seq)
                elif self._status_due(now):
                    self._publish_status(now, verdict)
            else:
                self._rate.reset()  # not commanding: nothing to fall behind
                if changed or self._status_due(now):
                    self._publish_status(now, verdict)

    def _track(self, now: int) -> None:
        a, tracker = self._assignment, self._tracker
        assert a is not None and tracker is not None
        own = self._board.get(self.id)
        master = self._board.get(a.spec.master)
        if own is None or master is None:
            return
        own_pose, master_pose = own[0], master[0]
        if not (own_pose.tracked and master_pose.tracked):
            return  # untracked for fewer than MISSING_FRAMES frames: nothing to act on
        frame_seq = own_pose.frame_seq
        if master_pose.frame_seq != frame_seq:
            return  # the other pose of this frame is still on its way
        if 0 <= self._computed_frame - frame_seq < FRAME_RESTART:
            return  # this frame (or a later one) has had its command
        if not self._pacer.ready(now):
            return
        self._computed_frame = frame_seq
        try:
            result = tracker.step(own_pose, master_pose)
            u = _finite_u(result.u)
        except GeometryError as err:
            self._count_geometry(err)
            tracker.note_hover()
            verdict = Verdict("holding", "hover", f"degenerate geometry: {err.what}")
            self._publish_command(now, "hover", (0.0, 0.0, 0.0, 0.0), frame_seq)
            self._publish_status(now, verdict, frame_seq=frame_seq)
            return
        self._last_result = result
        reason = self._guard_reason(own_pose, result, u, now)
        if reason:
            tracker.note_hover()
            self._publish_command(now, "hover", (0.0, 0.0, 0.0, 0.0), frame_seq)
            self._publish_status(
                now, Verdict("holding", "hover", reason), frame_seq=frame_seq, result=result
            )
            return
        mode: FlightMode = "hover" if result.converged else "move"
        self._publish_command(now, mode, (0.0, 0.0, 0.0, 0.0) if result.converged else u, frame_seq)
        verdict = Verdict("tracking", "track", "converged" if result.converged else "")
        news = (a.revision, verdict.reason, result.converged or result.within_tolerance)
        if news != self._last_status_news or (
            self._last_status_ns is None or now - self._last_status_ns >= TRACKING_STATUS_EVERY_NS
        ):
            self._publish_status(now, verdict, frame_seq=frame_seq, result=result)
            self._last_status_news = news

    def _guard_reason(
        self, own: BodyPose, result: TrackResult, u: tuple[float, ...], now: int
    ) -> str:
        if result.converged:
            return ""
        position = np.asarray(own.position, dtype=np.float64)
        yaw = result.error.slave_yaw
        others = self._board.near(own.position, self.control.min_separation_m, now, self.id)
        reason = separation_conflict(
            position,
            result.slave_velocity,
            u,
            yaw,
            others,
            self.control.min_separation_m,
            self._guard,
        )
        if reason:
            return reason
        fence = self.control.geofence
        if fence is not None:
            return geofence_breach(
                position, result.slave_velocity, u, yaw, fence.min, fence.max, self._guard
            )
        return ""

    # ----------------------------------------------------------- output

    def _status_due(self, now: int) -> bool:
        return self._last_status_ns is None or now - self._last_status_ns >= STATUS_EVERY_NS

    def _count_geometry(self, err: GeometryError) -> None:
        self.geometry_errors += 1
        (log.warning if self.geometry_errors == 1 else log.debug)(
            "%s: degenerate geometry (%d so far): %s", self.id, self.geometry_errors, err.what
        )

    def _publish_command(
        self,
        now: int,
        mode: FlightMode,
        u: tuple[float, float, float, float],
        frame_seq: int | None,
    ) -> None:
        self._cmd_seq += 1
        cmd = FlightCommand(
            drone=self.id,
            seq=self._cmd_seq,
            stamp_ns=self._wall(),
            mode=mode,
            u=u,
            source="controller",
            frame_seq=frame_seq,
        )
        self._cmd_pub.put(cmd)
        self.commands_sent += 1
        self._rate.note(now)

    def _publish_status(
        self,
        now: int,
        verdict: Verdict,
        *,
        frame_seq: int | None = None,
        result: TrackResult | None = None,
    ) -> None:
        result = result if result is not None else self._last_result
        a = self._assignment
        fields: dict[str, object] = {}
        if result is not None and a is not None:
            t = result.error.translation
            fields = {
                "translation": (float(t[0]), float(t[1]), float(t[2])),
                "distance_m": float(result.error.distance_m),
                "theta": float(result.error.theta),
                "converged": bool(
                    verdict.state == "tracking" and (result.converged or result.within_tolerance)
                ),
            }
        rate = self._rate.rate(now)
        lagging = rate is not None and self._rate.lagging(now)
        if lagging != self._lagging:
            self._lagging = lagging
            if lagging:
                log.warning(
                    "%s: %.1f commands/s, more than 5%% behind the control rate of %.0f Hz",
                    self.id,
                    rate,
                    self._rate.rate_hz,
                )
            elif rate is not None:  # not after a pause in commanding: that is no recovery
                log.info("%s: back at the control rate (%.1f commands/s)", self.id, rate)
        status = FormationStatus(
            drone=self.id,
            stamp_ns=self._wall(),
            revision=a.revision if a else 0,
            state=verdict.state,
            reason=verdict.reason,
            frame_seq=frame_seq,
            command_rate_hz=None if rate is None else round(rate, 2),
            lagging=lagging,
            **fields,  # type: ignore[arg-type]  # pydantic validates them
        )
        self._status_pub.put(status)
        self._last_status_ns = now
        if verdict.state != "tracking":
            self._last_status_news = None  # the next tracking status goes out at once
