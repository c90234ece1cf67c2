"""Closed-loop runs without processes: mocap sampling, the controller's tracker, the sim's airframe.

Each run samples the truth at the mocap rate into :class:`BodyPose` messages
(optionally with position noise and stamp jitter), feeds them to the same
:class:`~services.controller.tracker.FormationTracker` the service uses, at
most ``control_hz`` times a second, and flies the command on the simulator's
own airframe model (:class:`services.sim.dynamics.SimAirframe`, stepped in
process at the simulator's 200 Hz): ``u`` goes through the gateway's mapping
(:func:`services.gateway.commands.pcmd_from_u`) and the AT codec (float32 on
the wire) to the PCMD the simulated firmware flies, move or hover. Metrics
are taken from the truth, never from the noisy poses. Deterministic for a
given seed.
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from services.controller.pacing import Pacer
from services.controller.tracker import FormationTracker
from services.gateway.commands import pcmd_from_u
from services.sim.dynamics import AirframeState, Setpoint, SimAirframe
from shared.airframe import Airframe
from shared.ardrone import Pcmd, decode_command
from shared.fleet import ControlConfig, SimDynamicsConfig
from shared.geometry import FloatArray, SegmentAxis, formation_error, segment_from_pose
from shared.laws.protocol import ControlLaw
from shared.models import BodyPose, FormationSpec, Law

#: where the master's path starts and the paper's trials put the pointer, m
POINTER_AT = (0.0, 0.0, 1.0)

#: A master path: time s -> (position m world, yaw rad).
Path = Callable[[float], tuple[tuple[float, float, float], float]]


def still(position: tuple[float, float, float] = POINTER_AT, yaw: float = 0.0) -> Path:
    """A master that does not move."""
    return lambda _t: (position, yaw)


def line(
    velocity: tuple[float, float, float],
    start: tuple[float, float, float] = POINTER_AT,
    yaw: float = 0.0,
    after_s: float = 0.0,
) -> Path:
    """A master at ``start`` that moves at a constant ``velocity`` from ``after_s``."""

    def path(t: float) -> tuple[tuple[float, float, float], float]:
        s = max(0.0, t - after_s)
        return (
            (start[0] + velocity[0] * s, start[1] + velocity[1] * s, start[2] + velocity[2] * s),
            yaw,
        )

    return path


@dataclass
class Trace:
    """Truth of one slave over a run (one row per mocap frame)."""

    t: list[float] = field(default_factory=list)
    distance: list[float] = field(default_factory=list)
    theta: list[float] = field(default_factory=list)
    translation: list[FloatArray] = field(default_factory=list)
    hover: list[bool] = field(default_factory=list)

    def converged_at(self, pos_m: float = 0.1, yaw_rad: float = math.radians(3.0)) -> float | None:
        """First time from which |T| ≤ pos_m and |θ| ≤ yaw_rad hold to the end; None if never."""
        last_bad = None
        for i in range(len(self.t)):
            if self.distance[i] > pos_m or abs(self.theta[i]) > yaw_rad:
                last_bad = i
        if last_bad is None:
            return self.t[0] if self.t else None
        if last_bad == len(self.t) - 1:
            return None
        return self.t[last_bad + 1]

    def overshoot(self, settle_s: float | None = 1.0) -> float:
        """m, farthest the slave went past its goal, along the initial error's direction.

        Counted until ``settle_s`` after the law first converged (hover), so that
        the hover's later drift is not called overshoot; ``None`` counts the whole run.
        """
        t0 = self.translation[0]
        n = float(np.linalg.norm(t0))
        if n == 0:
            return 0.0
        unit = t0 / n
        end = math.inf
        if settle_s is not None:
            first = next((t for t, h in zip(self.t, self.hover, strict=True) if h), None)
            end = math.inf if first is None else first + settle_s
        past = [
            -float(np.dot(tr, unit))
            for t, tr in zip(self.t, self.translation, strict=True)
            if t <= end
        ]
        return max(0.0, *past)

    def max_distance_after(self, t_s: float) -> float:
        """m, the largest |T| from ``t_s`` on."""
        return max(d for t, d in zip(self.t, self.distance, strict=True) if t >= t_s)

    def mean_distance_after(self, t_s: float) -> float:
        """m, the mean |T| from ``t_s`` on."""
        vals = [d for t, d in zip(self.t, self.distance, strict=True) if t >= t_s]
        return sum(vals) / len(vals)

    def switches(self) -> int:
        """How many times the command flipped between move and hover."""
        return sum(1 for a, b in itertools.pairwise(self.hover) if a != b)


#: The simulator's physics step, s (``sim.rate_hz`` = 200).
SIM_STEP_S = 0.005
#: The setpoint of a hovering drone (PCMD flag 0).
HOVER = Setpoint(motors=True)


class SimPlant:
    """One simulated AR.Drone airframe, airborne from the start, flown by ``u``.

    The airframe is the simulator's (:mod:`services.sim.dynamics`); a command
    reaches it as the firmware would fly it: ``u`` mapped to a PCMD by the
    gateway's :func:`~services.gateway.commands.pcmd_from_u`, encoded and
    decoded by the AT codec (so its values are the float32 the wire carries),
    then flown as a progressive setpoint; hover is PCMD flag 0. The command in
    force is repeated every physics step, as the firmware holds its last PCMD.

    Args:
        position: start position, m, world (in the air; the floor is z = 0).
        yaw: start yaw, rad, CCW from world +x.
        params: the airframe's parameters (default: the simulator's).
        rng: its random source (hover drift, velocity noise).
        move_bias_mps2: not in the simulator (zero by default): a constant
            world-frame acceleration while flying a move, to test a law
            against small-command drift.
    """

    def __init__(
        self,
        position: tuple[float, float, float],
        yaw: float,
        params: SimDynamicsConfig | None,
        rng: np.random.Generator,
        move_bias_mps2: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self.airframe = SimAirframe(params or SimDynamicsConfig(), rng, (0.0, 0.0, 0.0), yaw)
        self.move_bias_mps2 = move_bias_mps2
        self._setpoint = HOVER
        # Airborne and hovering: the hover setpoint already through the dead time.
        x, y, z = position
        start = (float(x), float(y), float(z))
        while True:
            self.airframe.state.position = start
            self.airframe.state.velocity = (0.0, 0.0, 0.0)
            if self.airframe.applied == HOVER:
                break
            self.airframe.step(SIM_STEP_S, HOVER)
        self.time_s = 0.0

    @property
    def state(self) -> AirframeState:
        """The true state (position, velocity, yaw, ...)."""
        return self.airframe.state

    @property
    def hovering(self) -> bool:
        """Whether the command in force is hover (PCMD flag 0)."""
        return not self._setpoint.progressive

    def send(self, mode: str, u: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)) -> None:
        """Send a command now: 'move' flies ``u`` (an all-zero ``u`` hovers), 'hover' hovers."""
        if mode not in ("move", "hover"):
            raise ValueError(f"the plant flies 'move' or 'hover', not {mode!r}")
        pcmd = pcmd_from_u(u) if mode == "move" else Pcmd.hover()
        _, wire = decode_command(pcmd.encode(1))
        assert isinstance(wire, Pcmd)
        self._setpoint = (
            Setpoint(True, True, wire.roll, wire.pitch, wire.gaz, wire.yaw)
            if wire.progressive
            else HOVER
        )

    def step(self, dt: float) -> None:
        """Advance by ``dt`` s in physics steps of :data:`SIM_STEP_S`."""
        n = max(1, round(dt / SIM_STEP_S))
        h = dt / n
        bx, by = self.move_bias_mps2
        for _ in range(n):
            self.airframe.step(h, self._setpoint)
            if (bx or by) and self.airframe.applied.progressive:
                vx, vy, vz = self.airframe.state.velocity
                self.airframe.state.velocity = (vx + bx * h, vy + by * h, vz)
        self.time_s += dt


@dataclass
class Slave:
    """One simulated slave in a run."""

    plant: SimPlant
    tracker: FormationTracker
    master: int | None
    """Index of its master among the slaves, or None for the pointer."""
    trace: Trace = field(default_factory=Trace)


def _pose(
    body: str,
    seq: int,
    stamp_ns: int,
    position: tuple[float, float, float],
    yaw: float,
    span: float,
    axis: SegmentAxis,
) -> BodyPose:
    seg = segment_from_pose(position, yaw, span, axis)
    half = yaw / 2.0
    return BodyPose(
        body=body,
        frame_seq=seq,
        stamp_ns=stamp_ns,
        position=position,
        quaternion=(0.0, 0.0, math.sin(half), math.cos(half)),
        yaw=yaw,
        segment=(tuple(seg[0]), tuple(seg[1])),
        tracked=True,
        quality="ok",
    )


def run(
    specs: list[FormationSpec],
    starts: list[tuple[tuple[float, float, float], float]],
    path: Path,
    duration_s: float,
    *,
    laws: list[ControlLaw] | None = None,
    control: ControlConfig | None = None,
    mocap_hz: float = 100.0,
    control_hz: float | None = None,
    noise_m: float = 0.0,
    jitter_ms: float = 0.0,
    seed: int = 0,
    pointer_span_m: float = 0.5,
    dynamics: SimDynamicsConfig | None = None,
    move_bias_mps2: tuple[float, float] = (0.0, 0.0),
) -> list[Slave]:
    """Fly a chain: slave 0 follows the pointer on ``path``, slave k follows slave k-1.

    Args:
        specs: one formation per slave (its ``master`` field is not used).
        starts: each slave's (position m, yaw rad) at t = 0.
        path: the pointer's path.
        duration_s: s.
        laws: law instances to use instead of the specs' (for tuning).
        control: control defaults (rate, paper gains).
        mocap_hz: mocap frame rate, Hz.
        control_hz: at most this many commands a second (default: control's rate).
        noise_m: σ of the Gaussian noise on every marker coordinate, m.
        jitter_ms: σ of the Gaussian jitter on each pose's stamp, ms.
        seed: seeds the noise, the jitter and the airframes' drift and noise
            (slave ``k`` draws from ``numpy.random.default_rng([seed, k])``, as
            the simulator's drone ``k`` does).
        dynamics: the airframes' parameters (default: the simulator's). The
            law assumes the default :class:`~shared.airframe.Airframe` whatever
            they are, so changing its fields here is a model error.
        move_bias_mps2: a world-frame acceleration added while moving (not in
            the simulator: a model error to test against).

    Returns:
        The slaves, each with its truth trace.
    """
    control = control or ControlConfig()
    rate = control_hz if control_hz is not None else control.control_rate_hz
    rng = random.Random(seed)
    slaves: list[Slave] = []
    for k, (spec, (pos, yaw)) in enumerate(zip(specs, starts, strict=True)):
        tracker = FormationTracker(
            spec, control, Airframe(), "+y", law=laws[k] if laws else None, master_is_drone=k > 0
        )
        plant = SimPlant(pos, yaw, dynamics, np.random.default_rng([seed, k]), move_bias_mps2)
        slaves.append(Slave(plant, tracker, None if k == 0 else k - 1))
    frame_dt = 1.0 / mocap_hz
    pacers = [Pacer(rate) for _ in slaves]
    hovering = [True] * len(slaves)
    n_frames = round(duration_s * mocap_hz)
    shapes = [s.tracker.shape for s in slaves]
    for seq in range(n_frames + 1):
        t = seq * frame_dt
        stamp = round(t * 1e9 + rng.gauss(0.0, jitter_ms * 1e6)) + 10**9
        p_pos, p_yaw = path(t)
        noisy = (lambda v: v + rng.gauss(0.0, noise_m)) if noise_m > 0 else (lambda v: v)
        pointer = _pose(
            "pointer", seq, stamp, tuple(noisy(c) for c in p_pos), p_yaw, pointer_span_m, "+x"
        )
        poses = [
            _pose(
                f"d{k + 1}",
                seq,
                stamp,
                tuple(noisy(c) for c in s.plant.state.position),
                s.plant.state.yaw,
                s.tracker.spec.slave_length_m,
                "+y",
            )
            for k, s in enumerate(slaves)
        ]
        for k, s in enumerate(slaves):
            master = pointer if s.master is None else poses[s.master]
            s.tracker.observe_own(poses[k])
            s.tracker.observe_master(master)
            if pacers[k].ready(round(t * 1e9)):
                res = s.tracker.step(poses[k], master)
                hovering[k] = res.converged
                s.plant.send("hover" if res.converged else "move", tuple(res.u))
            # Truth, from the exact segments.
            if s.master is None:
                m_seg = segment_from_pose(p_pos, p_yaw, pointer_span_m, "+x")
            else:
                ms = slaves[s.master].plant.state
                m_seg = segment_from_pose(
                    ms.position, ms.yaw, slaves[s.master].tracker.spec.slave_length_m, "+y"
                )
            st = s.plant.state
            own_seg = segment_from_pose(st.position, st.yaw, s.tracker.spec.slave_length_m, "+y")
            err = formation_error(m_seg, own_seg, shapes[k], "+y")
            s.trace.t.append(t)
            s.trace.distance.append(err.distance_m)
            s.trace.theta.append(err.theta)
            s.trace.translation.append(np.array(err.translation))
            s.trace.hover.append(hovering[k])
        for s in slaves:
            s.plant.step(frame_dt)
    return slaves


def paper_start(
    which: str, yaw_offset_deg: float = 10.0, dz_m: float = 0.1
) -> tuple[tuple[float, float, float], float]:
    """A slave start of the paper's trials, for the pointer at :data:`POINTER_AT`, heading +x.

    ``which`` is ``"approach"`` (the master came closer: |T| = 1.0 m, the slave
    must back away) or ``"away"`` (the master left: |T| = 1.5 m, the slave must
    close in). The goal is at (0, L, z) with L = 2 m; the slave starts on the
    goal's normal line, ``dz_m`` off in height, its yaw ``yaw_offset_deg`` off,
    such that |T| is exactly the paper's.
    """
    total = {"approach": 1.0, "away": 1.5}[which]
    horizontal = math.sqrt(total**2 - dz_m**2)
    y = 2.0 - horizontal if which == "approach" else 2.0 + horizontal
    yaw = -math.pi / 2.0 + math.radians(yaw_offset_deg if which == "approach" else -yaw_offset_deg)
    return ((0.0, y, POINTER_AT[2] - dz_m), yaw)


def paper_spec(law: Law) -> FormationSpec:
    """The paper's rectangle: Lp = Lq = 0.5 m, L = 2.0 m, Δ = 0.1 m, δ = 3°."""
    return FormationSpec(
        master="pointer", shape="rectangle", distance_m=2.0, master_span_m=0.5, law=law
    )
