"""A small simulated world in real processes, for closed-loop tests and benchmarks.

:class:`World` runs, on the caller's Zenoh router:

* one ``wingman sim`` with its own fleet file: fresh loopback drone addresses,
  its own NatNet command and data ports, the router as its Zenoh endpoint;
* ``wingman mocap`` reading the sim's NatNet server (libmotioncapture);
* per drone one ``wingman gateway`` and one ``wingman controller``.

The caller's own Zenoh session publishes what an operator would (take-off
commands, ``FormationAssignment``, ``SimOcclude``) and records what comes back:
the ground truth (``wingman/sim/truth``), telemetry, formation statuses and
the simulator's events (``wingman/sim/events``: the PCMD flag each firmware
executes, occlusions). Every judgement is made on the truth: the formation
error of each assigned drone is recomputed from the true poses with
:func:`shared.geometry.formation_error`, never taken from the controller.

Usage::

    with World(tmp_path, zenoh_router, drones=[DroneAt("d1", (0, 1), -80)]) as w:
        w.take_off()
        w.assign("d1", FormationSpec(master="pointer", shape="rectangle", distance_m=2))
        w.wait_converged(["d1"])
"""

from __future__ import annotations

import contextlib
import math
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from services.report.metrics import ErrorSeries, Metrics, Tolerances, compute_metrics
from shared.ardrone import CtrlState
from shared.bus import Bus, ZenohOptions
from shared.errors import GeometryError
from shared.fleet import Fleet, load_fleet
from shared.geometry import FormationError, SegmentAxis, formation_error, segment_from_pose
from shared.host import loopback_block
from shared.models import (
    BodyTruth,
    FlightCommand,
    FlightMode,
    FormationAssignment,
    FormationSpec,
    FormationStatus,
    SimTruth,
    Telemetry,
)
from shared.models.mocap import MocapStatus
from shared.models.pointer import PointerSet
from shared.models.sim_events import OcclusionMode, SimEvent, SimEventKind, SimOcclude
from tests.support.procs import env_for_child, wingman_command

T = TypeVar("T")
NS = 1_000_000_000


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class DroneAt:
    """A simulated drone: where it stands on the floor before take-off.

    Attributes:
        id: its id.
        at: (x, y) on the floor, m; it takes off to about 1 m above it.
        yaw_deg: its heading, deg CCW from world x.
        span_m: its marker span Lq, m (formation segment along its body +y).
    """

    id: str
    at: tuple[float, float]
    yaw_deg: float = 0.0
    span_m: float = 0.5


@dataclass(frozen=True)
class BodyAt:
    """A tracked body that is not a drone (a master): the pointer, or a still marker.

    Attributes:
        id: its id; the first body is the one ``--pointer`` scripts move.
        at: its position, m.
        yaw_deg: its heading, deg CCW from world x (segment O -> p along it).
        span_m: its marker span Lp, m.
    """

    id: str
    at: tuple[float, float, float]
    yaw_deg: float = 0.0
    span_m: float = 0.5


@dataclass(frozen=True)
class Sample:
    """One drone's formation error at one truth message.

    Attributes:
        stamp_ns: the truth's stamp (``time.time_ns()`` in the simulator).
        error: recomputed from the true poses.
        hover: whether the drone's firmware was flying PCMD flag 0 (hover) then.
        truth: the drone's true state.
    """

    stamp_ns: int
    error: FormationError
    hover: bool
    truth: BodyTruth


@dataclass
class _Proc:
    name: str
    proc: subprocess.Popen[bytes]
    log: Path


@dataclass
class _Assigned:
    assignment: FormationAssignment
    put_ns: int
    samples: list[Sample] = field(default_factory=list)


class WorldError(AssertionError):
    """A process of the world died, or a wait timed out; carries the log tails."""


class World:
    """A simulated world of real processes; a context manager.

    Args:
        tmp_path: where the fleet file and every process's log go.
        router: the Zenoh router's endpoint (the ``zenoh_router`` fixture).
        drones: the simulated drones.
        bodies: the other bodies (masters); default one pointer at (0, 0, 1).
        pointer: the ``--pointer`` script of the first body.
        seed: the simulator's seed.
        mocap_rate_hz: the NatNet frame rate (and what ingestion expects).
        control: the fleet's ``control`` section (defaults otherwise).
        sim: the fleet's ``sim`` section (defaults otherwise).
        occlude: ``--occlude`` windows of the simulator, e.g. ``d2@10s+1.5s``.
        controllers: drones that get a controller (default: every drone).
    """

    def __init__(
        self,
        tmp_path: Path,
        router: str,
        drones: Sequence[DroneAt],
        bodies: Sequence[BodyAt] = (BodyAt("pointer", (0.0, 0.0, 1.0)),),
        *,
        pointer: str = "still",
        seed: int = 0,
        mocap_rate_hz: float = 100.0,
        control: dict[str, Any] | None = None,
        sim: dict[str, Any] | None = None,
        occlude: Sequence[str] = (),
        controllers: Iterable[str] | None = None,
    ) -> None:
        self.dir = tmp_path
        self.router = router
        self.drones = list(drones)
        self.bodies = list(bodies)
        self.pointer = pointer
        self.occlude_args = list(occlude)
        self.controlled = list(controllers) if controllers is not None else [d.id for d in drones]
        self.command_port = free_udp_port()
        self.data_port = free_udp_port()
        self.fleet_path, self.fleet = self._write_fleet(seed, mocap_rate_hz, control, sim)
        self._procs: list[_Proc] = []
        self._stack = contextlib.ExitStack()
        self._lock = threading.Lock()
        self.truth: SimTruth | None = None
        self.truths = 0
        self.telemetry: dict[str, Telemetry] = {}
        self.statuses: dict[str, list[tuple[int, FormationStatus]]] = {}
        self.events: list[SimEvent] = []
        self.mocap_status: MocapStatus | None = None
        self._hover: dict[str, bool] = {}
        self._assigned: dict[str, _Assigned] = {}
        self._revision: dict[str, int] = {}
        self._cmd_seq = 0
        self._spans: dict[str, tuple[float, SegmentAxis]] = {
            d.id: (d.span_m, "+y") for d in self.drones
        } | {b.id: (b.span_m, "+x") for b in self.bodies}
        self.bus: Bus | None = None

    # ------------------------------------------------------------------ set-up

    def _write_fleet(
        self,
        seed: int,
        mocap_rate_hz: float,
        control: dict[str, Any] | None,
        sim: dict[str, Any] | None,
    ) -> tuple[Path, Fleet]:
        addresses = loopback_block(len(self.drones))
        data: dict[str, Any] = {
            "zenoh": {"connect": [self.router]},
            "drones": [
                {
                    "id": d.id,
                    "address": address,
                    "marker_span_m": d.span_m,
                    "segment_axis": "+y",
                    "start": {"position": [d.at[0], d.at[1], 0.0], "yaw_deg": d.yaw_deg},
                }
                for d, address in zip(self.drones, addresses, strict=True)
            ],
            "bodies": [
                {
                    "id": b.id,
                    "marker_span_m": b.span_m,
                    "segment_axis": "+x",
                    "start": {"position": list(b.at), "yaw_deg": b.yaw_deg},
                }
                for b in self.bodies
            ],
            "mocap": {
                "source": "optitrack",
                "host": "127.0.0.1",
                "options": {"port_command": self.command_port},
                "rate_hz": mocap_rate_hz,
            },
            "sim": {"seed": seed, **(sim or {})},
        }
        if control:
            data["control"] = control
        path = self.dir / "world-fleet.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return path, load_fleet(path)

    def _start(self, name: str, *args: str) -> None:
        log = self.dir / f"{name}.log"
        out = open(log, "wb")  # noqa: SIM115 (closed in _stop)
        self._stack.callback(out.close)
        proc = subprocess.Popen(
            wingman_command(*args, "--config", str(self.fleet_path)),
            env=env_for_child(),
            stdout=out,
            stderr=subprocess.STDOUT,
        )
        self._procs.append(_Proc(name, proc, log))

    def __enter__(self) -> World:
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close(check=exc[0] is None)
        if exc[0] is not None:  # pytest shows a failing test's stdout: the processes' last words
            print(self._died(self._procs))

    def _open(self) -> None:
        bus = self._stack.enter_context(Bus(ZenohOptions(connect=(self.router,))))
        self.bus = bus
        keys = bus.keys
        bus.subscribe(keys.sim_truth(), SimTruth, self._on_truth)
        bus.subscribe(keys.telemetry("*"), Telemetry, self._on_telemetry)
        bus.subscribe(keys.formation_status("*"), FormationStatus, self._on_status)
        bus.subscribe(keys.sim_events(), SimEvent, self._on_event)
        bus.subscribe(keys.mocap_status(), MocapStatus, self._on_mocap_status)
        bus.serve(keys.formation("*"), self._answer_assignments)
        self._cmd_pub = {d.id: bus.publisher(keys.command(d.id), block=True) for d in self.drones}

        occlusions = [a for o in self.occlude_args for a in ("--occlude", o)]
        self._start(
            "sim",
            "sim",
            "--natnet-data-port",
            str(self.data_port),
            "--pointer",
            self.pointer,
            "--live",
            *occlusions,
        )
        self._start("mocap", "mocap")
        for d in self.drones:
            self._start(f"gateway-{d.id}", "gateway", "--drone", d.id, "--at-bind", "127.0.0.1:0")
        for ident in self.controlled:
            self._start(f"controller-{ident}", "controller", "--drone", ident)

        body_ids = {d.id for d in self.drones} | {b.id for b in self.bodies}
        self.wait(lambda: self.truth is not None, 30, "the simulator's truth")
        self.wait(
            lambda: (
                (s := self.mocap_status) is not None and s.connected and body_ids <= set(s.tracked)
            ),
            30,
            "wingman mocap tracking every body",
        )
        self.wait(
            lambda: all(
                (t := self.telemetry.get(d.id)) is not None and t.config == "ok"
                for d in self.drones
            ),
            30,
            "every gateway's navdata link and configuration",
        )
        self.wait(
            lambda: all(self.statuses.get(d) for d in self.controlled),
            30,
            "a status from every controller",
        )

    def close(self, *, check: bool = False) -> None:
        """Stop every process (SIGTERM together, then wait), close the session.

        With ``check``, raise if a process had died before the end.
        """
        dead = [p for p in self._procs if p.proc.poll() is not None]
        for p in self._procs:
            if p.proc.poll() is None:
                p.proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 10.0
        for p in self._procs:
            try:
                p.proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.proc.kill()
                p.proc.wait()
        self._stack.close()
        if check and dead:
            raise WorldError(self._died(dead))

    # ------------------------------------------------------------------ records

    def _on_truth(self, truth: SimTruth) -> None:
        bodies = {b.body: b for b in truth.bodies}
        with self._lock:
            self.truth = truth
            self.truths += 1
            for drone, a in self._assigned.items():
                err = self._error(a.assignment.spec, drone, bodies)
                if err is not None and truth.stamp_ns >= a.put_ns:
                    a.samples.append(
                        Sample(truth.stamp_ns, err, self._hover.get(drone, True), bodies[drone])
                    )

    def _on_telemetry(self, t: Telemetry) -> None:
        with self._lock:
            self.telemetry[t.drone] = t

    def _on_status(self, s: FormationStatus) -> None:
        with self._lock:
            self.statuses.setdefault(s.drone, []).append((time.time_ns(), s))

    def _on_event(self, e: SimEvent) -> None:
        with self._lock:
            self.events.append(e)
            if e.kind in ("pcmd_move", "pcmd_hover"):
                self._hover[e.body] = e.kind == "pcmd_hover"

    def _on_mocap_status(self, s: MocapStatus) -> None:
        self.mocap_status = s

    def _answer_assignments(self, _selector: str) -> list[tuple[str, FormationAssignment]]:
        assert self.bus is not None
        with self._lock:
            return [(self.bus.keys.formation(d), a.assignment) for d, a in self._assigned.items()]

    # ------------------------------------------------------------------ waiting

    def _died(self, procs: Iterable[_Proc]) -> str:
        parts = []
        for p in procs:
            tail = p.log.read_text(errors="replace")[-3000:] if p.log.exists() else ""
            parts.append(f"--- {p.name} exited with {p.proc.returncode}:\n{tail}")
        return "\n".join(parts)

    def check_alive(self) -> None:
        """Raise :class:`WorldError` with the log of any process that has exited."""
        dead = [p for p in self._procs if p.proc.poll() is not None]
        if dead:
            raise WorldError(self._died(dead))

    def wait(
        self, condition: Callable[[], T], timeout: float, what: str, interval: float = 0.02
    ) -> T:
        """Poll ``condition`` until truthy; fail (with the logs) after ``timeout`` s or a death."""
        deadline = time.monotonic() + timeout
        while True:
            value = condition()
            if value:
                return value
            self.check_alive()
            if time.monotonic() > deadline:
                raise WorldError(f"timed out after {timeout} s waiting for {what}")
            time.sleep(interval)

    def log(self, name: str) -> str:
        """The log of process ``name`` (``sim``, ``mocap``, ``gateway-d1``, ``controller-d1``)."""
        return (self.dir / f"{name}.log").read_text(errors="replace")

    # ------------------------------------------------------------------ acting

    def command(self, drone: str, mode: FlightMode) -> None:
        """Publish a FlightCommand (source 'test') to ``drone``."""
        self._cmd_seq += 1
        self._cmd_pub[drone].put(
            FlightCommand(
                drone=drone, seq=self._cmd_seq, stamp_ns=time.time_ns(), mode=mode, source="test"
            )
        )

    def take_off(self, drones: Iterable[str] | None = None, timeout: float = 40.0) -> None:
        """Take off, re-sending ``takeoff`` each second until telemetry says flying; then
        wait until each drone hovers at about 1 m (navdata HOVERING, truth climb rate ~0)."""
        ids = list(drones) if drones is not None else [d.id for d in self.drones]
        sent: dict[str, float] = {}

        def flying() -> bool:
            now = time.monotonic()
            done = True
            for d in ids:
                t = self.telemetry.get(d)
                if t is not None and t.flying:
                    continue
                done = False
                if now - sent.get(d, -math.inf) >= 1.0:
                    self.command(d, "takeoff")
                    sent[d] = now
            return done

        self.wait(flying, timeout, f"{ids} flying")

        def settled() -> bool:
            for d in ids:
                t = self.telemetry.get(d)
                b = self.body(d)
                if t is None or (t.ctrl_state >> 16) != CtrlState.HOVERING:
                    return False
                if not (0.9 <= b.position[2] <= 1.1 and abs(b.velocity[2]) < 0.05):
                    return False
            return True

        self.wait(settled, timeout, f"{ids} hovering at about 1 m")

    def assign(self, drone: str, spec: FormationSpec) -> FormationAssignment:
        """Put a new assignment revision for ``drone``; its truth samples start now."""
        assert self.bus is not None
        rev = self._revision.get(drone, 0) + 1
        self._revision[drone] = rev
        now = time.time_ns()
        a = FormationAssignment(
            drone=drone, revision=rev, spec=spec, assigned_at_ns=now, assigned_by="test"
        )
        with self._lock:
            self._assigned[drone] = _Assigned(a, now)
        self.bus.put(self.bus.keys.formation(drone), a)
        return a

    def clear(self, drone: str) -> None:
        """Delete ``drone``'s assignment."""
        assert self.bus is not None
        with self._lock:
            self._assigned.pop(drone, None)
        self.bus.delete(self.bus.keys.formation(drone))

    def occlude(self, body: str, duration_s: float, mode: OcclusionMode = "untracked") -> int:
        """Lose ``body`` from the mocap now for ``duration_s``; returns when it was asked (ns)."""
        assert self.bus is not None
        asked = time.time_ns()
        self.bus.put(
            self.bus.keys.sim_occlude(),
            SimOcclude(body=body, duration_s=duration_s, mode=mode),
        )
        return asked

    def place(self, body: str, position: tuple[float, float, float], yaw: float = 0.0) -> None:
        """Park a non-drone body at a pose (PointerSet)."""
        assert self.bus is not None
        self.bus.put(
            self.bus.keys.sim_pointer_set(), PointerSet(body=body, position=position, yaw=yaw)
        )

    # ------------------------------------------------------------------ judging

    def body(self, ident: str) -> BodyTruth:
        """The latest true state of body ``ident``."""
        truth = self.truth
        assert truth is not None
        return next(b for b in truth.bodies if b.body == ident)

    def segment(self, ident: str, bodies: dict[str, BodyTruth] | None = None) -> np.ndarray:
        """Body ``ident``'s formation segment from its true pose."""
        b = (bodies or {x.body: x for x in self.truth.bodies})[ident]
        span, axis = self._spans[ident]
        return segment_from_pose(b.position, b.yaw, span, axis)

    def _error(
        self, spec: FormationSpec, drone: str, bodies: dict[str, BodyTruth]
    ) -> FormationError | None:
        if spec.master not in bodies or drone not in bodies:
            return None
        try:
            return formation_error(
                self.segment(spec.master, bodies), self.segment(drone, bodies), spec.geometry
            )
        except GeometryError:
            return None

    def spec(self, drone: str) -> FormationSpec:
        """The spec in force for ``drone``."""
        return self._assigned[drone].assignment.spec

    def error(self, drone: str) -> FormationError:
        """``drone``'s formation error now, from the latest truth."""
        with self._lock:
            samples = self._assigned[drone].samples
            if samples:
                return samples[-1].error
        truth = self.truth
        assert truth is not None
        err = self._error(self.spec(drone), drone, {b.body: b for b in truth.bodies})
        assert err is not None
        return err

    def samples(self, drone: str, since_ns: int = 0) -> list[Sample]:
        """The truth samples of ``drone``'s assignment in force, from ``since_ns``."""
        with self._lock:
            return [s for s in self._assigned[drone].samples if s.stamp_ns >= since_ns]

    def assigned_at(self, drone: str) -> int:
        """When the assignment in force was put, ns."""
        return self._assigned[drone].put_ns

    def in_band(self, drone: str, sample: Sample, slack: float = 1.0) -> bool:
        """``|T| <= slack·Δ`` and ``|θ| <= slack·δ`` of the spec in force."""
        spec = self.spec(drone)
        return (
            sample.error.distance_m <= slack * spec.position_tolerance_m
            and abs(sample.error.theta) <= slack * spec.yaw_tolerance_rad
        )

    def held(self, drone: str, hold_s: float, slack: float = 1.0) -> bool:
        """In band (``slack``·Δ, ``slack``·δ) over every truth sample of the last ``hold_s``."""
        samples = self.samples(drone)
        if not samples or (samples[-1].stamp_ns - samples[0].stamp_ns) < hold_s * NS:
            return False
        since = samples[-1].stamp_ns - int(hold_s * NS)
        recent = [s for s in samples if s.stamp_ns >= since]
        return all(self.in_band(drone, s, slack) for s in recent)

    def wait_converged(
        self, drones: Iterable[str], timeout: float = 30.0, hold_s: float = 1.0, slack: float = 1.0
    ) -> None:
        """Wait until every drone has been in band (truth) for ``hold_s``."""
        ids = list(drones)

        def ok() -> bool:
            return all(self.held(d, hold_s, slack) for d in ids)

        try:
            self.wait(ok, timeout, f"{ids} converged (truth) for {hold_s} s")
        except WorldError as err:
            errors = {
                d: (round(e.distance_m, 3), round(math.degrees(e.theta), 1))
                for d in ids
                for e in [self.error(d)]
            }
            raise WorldError(f"{err}; |T| (m), θ (deg) now: {errors}") from None

    def series(self, drone: str) -> ErrorSeries:
        """The truth samples of ``drone``'s assignment as a report series (t = 0 at the put)."""
        t0 = self.assigned_at(drone)
        samples = self.samples(drone)
        return ErrorSeries.of(
            [(s.stamp_ns - t0) / NS for s in samples],
            [s.error.distance_m for s in samples],
            [s.error.theta for s in samples],
            [s.error.translation for s in samples],
        )

    def metrics(self, drone: str, *, hold_s: float | None = None, steady_s: float = 2.0) -> Metrics:
        """The report's metrics (time to Δ/δ, overshoot, steady error) on the truth."""
        spec = self.spec(drone)
        tol = Tolerances(spec.position_tolerance_m, spec.yaw_tolerance_deg)
        return compute_metrics(self.series(drone), tol, hold_s=hold_s, steady_window_s=steady_s)

    def sim_events(
        self, body: str | None = None, kind: SimEventKind | None = None, since_ns: int = 0
    ) -> list[SimEvent]:
        """The simulator's events so far, filtered."""
        with self._lock:
            return [
                e
                for e in self.events
                if (body is None or e.body == body)
                and (kind is None or e.kind == kind)
                and e.stamp_ns >= since_ns
            ]

    def hovering(self, drone: str) -> bool:
        """Whether ``drone``'s firmware flies PCMD flag 0 now (per the simulator's events)."""
        with self._lock:
            return self._hover.get(drone, True)

    def status(self, drone: str) -> FormationStatus | None:
        """``drone``'s latest FormationStatus."""
        with self._lock:
            got = self.statuses.get(drone)
            return got[-1][1] if got else None

    def statuses_of(self, drone: str, since_ns: int = 0) -> list[FormationStatus]:
        """``drone``'s statuses received from ``since_ns`` (the test's clock, ns)."""
        with self._lock:
            return [s for t, s in self.statuses.get(drone, []) if t >= since_ns]


def beside(
    center: Sequence[float], heading_deg: float, side: str, distance: float, along: float = 0.0
) -> tuple[float, float]:
    """The point ``distance`` m to the ``side`` of a segment centred on ``center`` heading
    ``heading_deg``, and ``along`` m ahead: where a slave's midpoint goes (x, y)."""
    h = math.radians(heading_deg)
    s = 1.0 if side == "left" else -1.0
    d = (math.cos(h), math.sin(h))
    n = (-d[1], d[0])
    return (
        center[0] + s * distance * n[0] + along * d[0],
        center[1] + s * distance * n[1] + along * d[1],
    )
