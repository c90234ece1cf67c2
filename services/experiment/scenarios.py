"""Every experiment as data: its fleet, its formations, its timeline, its rates and its goal.

Pure: no I/O, no clock. The paper's parameters (Sec. III) are the defaults:
Lp = Lq = 0.5 m, L = 2.0 m, Δ = 0.1 m, δ = 3°, motion capture at 60 Hz and the
``paper`` law's control at 6 Hz. The ``default`` law runs at the fleet's default
control rate (:class:`shared.fleet.ControlConfig`, 30 Hz, the rate it is
designed for); both keep the 60 Hz motion capture.

A run's timeline, from the moment every drone hovers at its take-off height:

1. ``lead_script`` (if any) moves the pointer for ``lead_s`` seconds, with no
   formation assigned: the paper's "pointer brought toward the drone" (Fig. 4)
   or "moved away" (Fig. 5);
2. every slave is assigned its formation at once: the report's t = 0;
3. ``motion_script`` (if any) moves the pointer from ``motion_delay_s`` after
   t = 0 until the end;
4. at ``duration_s`` (``short_duration_s`` under ``--short``) the formations
   are cleared (the controllers go idle, which ends the measured flight) and
   the drones land.

Scripts are the simulator's own ``--pointer`` language (``services/sim/pointer.py``);
the runner plays them live, each relative to its first pose, so the pointer
never jumps when one starts (see :mod:`services.sim.live_pointer`).

Every drone starts on the ground below its goal in the formation it will be
given (the pointer at its start pose, every master of a chain at its own start),
its yaw off by ``yaw_offset_deg``: after take-off it hovers in its place, as
the paper's drone did before the pointer was moved.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from services.report.summary import SlaveReport
from shared.fleet import ControlConfig
from shared.models import FormationSpec
from shared.models.formation import Law

#: The paper's lengths, m: the pointer's and the drone's segments, and their distance.
LP_M = 0.5
LQ_M = 0.5
L_M = 2.0
#: The paper's permissible errors Δ (m) and δ (deg).
DELTA_M = 0.1
DELTA_DEG = 3.0
#: The paper's motion-capture rate (1/60 s) and control rate (1/6 s), Hz.
PAPER_MOCAP_HZ = 60.0
PAPER_CONTROL_HZ = 6.0
#: The simulated drone's take-off height (``sim.drone.dynamics.takeoff_altitude_m``), m.
TAKEOFF_ALTITUDE_M = 1.0
#: The laws every experiment flies, in this order.
LAWS: tuple[Law, ...] = ("paper", "default")

GoalKind = Literal["converge", "steady_error", "chain_ratio"]


def default_control_hz() -> float:
    """The fleet's default control rate (the ``default`` law's design rate), Hz."""
    return float(ControlConfig.model_fields["control_rate_hz"].default)


@dataclass(frozen=True)
class Goal:
    """What a run must show for the experiment to pass. W is the steady window (each
    slave's ``metrics.steady_window_s``), Δ and δ each slave's tolerances.

    * ``converge``: every slave is in band (|T| ≤ Δ and |θ| ≤ δ) over the last W
      seconds of its flight, at least: its time to converge is at least W before
      the flight's end (so its steady error is within Δ too);
    * ``steady_error``: every slave's mean steady error (mean |T| over the last W
      s) ≤ ``value`` m;
    * ``chain_ratio``: the last slave's mean steady error ≤ ``value`` × the first's.

    :meth:`check` says why in one line that names the criterion and the numbers.
    """

    kind: GoalKind
    value: float | None = None

    def describe(self, window_s: float) -> str:
        """The criterion in one line, for the table and the page."""
        if self.kind == "converge":
            return (
                f"every slave in band (|T| ≤ Δ and |θ| ≤ δ) over the last {window_s:g} s "
                "of its flight"
            )
        if self.kind == "steady_error":
            return f"steady error (mean |T| over the last {window_s:g} s) ≤ {self.value:.2f} m"
        return (
            f"last slave's steady error (mean |T| over the last {window_s:g} s) "
            f"≤ {self.value:g} × the first's"
        )

    def check(self, slaves: Sequence[SlaveReport]) -> tuple[bool, str]:
        """Whether ``slaves`` (in chain order) meet the goal, and why: one line naming
        the criterion, then each slave's numbers."""
        if not slaves:
            return False, "no slave in the report"
        if self.kind == "converge":
            return _check_converged(slaves)
        errors = [s.metrics.steady_error_mean_m for s in slaves]
        window = slaves[0].metrics.steady_window_s
        steady = f"steady error (mean |T| over the last {window:g} s)"
        if any(e is None for e in errors):
            missing = [s.drone for s, e in zip(slaves, errors, strict=True) if e is None]
            return False, f"{steady}: none for {', '.join(missing)}"
        values = [float(e) for e in errors if e is not None]
        assert self.value is not None
        if self.kind == "steady_error":
            worst = max(values)
            ok = worst <= self.value
            each = ", ".join(f"{s.drone} {v:.3f} m" for s, v in zip(slaves, values, strict=True))
            return ok, f"{steady} {'≤' if ok else '>'} {self.value:.2f} m: {each}"
        first, last = values[0], values[-1]
        ratio = last / first if first > 0 else math.inf
        ok = last <= self.value * first
        return ok, (
            f"last/first {steady} {'≤' if ok else '>'} {self.value:g}: "
            f"{slaves[-1].drone}/{slaves[0].drone} = {last:.3f}/{first:.3f} m = {ratio:.2f}"
        )


def _check_converged(slaves: Sequence[SlaveReport]) -> tuple[bool, str]:
    """The ``converge`` goal: every slave in band over at least the last W s of its flight."""
    first = slaves[0]
    window = first.metrics.steady_window_s
    same = all(
        (s.position_tolerance_m, s.yaw_tolerance_deg)
        == (first.position_tolerance_m, first.yaw_tolerance_deg)
        for s in slaves
    )
    band = (
        f"|T| ≤ Δ = {first.position_tolerance_m:g} m and |θ| ≤ δ = {first.yaw_tolerance_deg:g}°"
        if same
        else "|T| ≤ Δ and |θ| ≤ δ"
    )
    ok = True
    each: list[str] = []
    for s in slaves:
        m = s.metrics
        steady = (
            "" if m.steady_error_mean_m is None else f", steady error {m.steady_error_mean_m:.3f} m"
        )
        settled, end = m.time_to_converge_s, m.flight_end_s
        if end is None:
            ok = False
            each.append(f"{s.drone} has no flight")
        elif settled is None:
            ok = False
            each.append(f"{s.drone} not in band at the end of its flight ({end:.2f} s{steady})")
        elif end - settled < window - 1e-9:
            ok = False
            each.append(
                f"{s.drone} in band only from {settled:.2f} s to {end:.2f} s "
                f"({end - settled:.2f} s{steady})"
            )
        else:
            each.append(f"{s.drone} from {settled:.2f} s to {end:.2f} s{steady}")
    held = "held" if ok else "not held"
    return ok, f"{band} {held} over the last {window:g} s of the flight: {'; '.join(each)}"


@dataclass(frozen=True)
class Slave:
    """One simulated drone and the formation it is given."""

    drone: str
    master: str
    #: m, world; its start on the ground (z = 0) below its goal.
    start_xy: tuple[float, float]
    #: deg, CCW from world x: its nose's heading at the start.
    yaw_deg: float
    distance_m: float = L_M
    span_m: float = LQ_M

    def spec(self, law: Law, master_span_m: float) -> FormationSpec:
        """The paper's rectangle behind its master, flown by ``law``."""
        return FormationSpec(
            master=self.master,
            shape="rectangle",
            distance_m=self.distance_m,
            master_span_m=master_span_m,
            slave_span_m=self.span_m,
            position_tolerance_m=DELTA_M,
            yaw_tolerance_deg=DELTA_DEG,
            law=law,
        )


@dataclass(frozen=True)
class Scenario:
    """One experiment: flown once per law, each run recorded and reported."""

    name: str
    title: str
    description: str
    slaves: tuple[Slave, ...]
    #: m, world; the pointer's start (its segment O -> p along its +x, centred here).
    pointer_start: tuple[float, float, float]
    duration_s: float
    short_duration_s: float
    goal: Goal
    pointer_yaw_deg: float = 0.0
    pointer_span_m: float = LP_M
    #: Played before the assignment, for ``lead_s`` seconds (``--pointer`` language).
    lead_script: str | None = None
    lead_s: float = 0.0
    #: Played from ``motion_delay_s`` after the assignment to the end.
    motion_script: str | None = None
    motion_delay_s: float = 0.0
    mocap_rate_hz: float = PAPER_MOCAP_HZ
    paper_control_hz: float = PAPER_CONTROL_HZ
    #: The paper's trial to set beside the runs ("fig4", "fig5"), if any.
    reference: str | None = None
    #: W of the report's steady error, s.
    steady_window_s: float = 2.0
    laws: tuple[Law, ...] = LAWS
    #: sim.seed of every run (hover drift, noise): same seed, same draws.
    seed: int = 0
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def drones(self) -> list[str]:
        """Every slave, in chain order."""
        return [s.drone for s in self.slaves]

    def duration(self, short: bool = False, override_s: float | None = None) -> float:
        """From the assignment to the end, s."""
        if override_s is not None:
            return override_s
        return self.short_duration_s if short else self.duration_s

    def control_hz(self, law: Law) -> float:
        """The control rate a run of ``law`` uses, Hz."""
        return self.paper_control_hz if law == "paper" else default_control_hz()

    def span_of(self, body: str) -> float:
        """Lp of a master: the pointer's span, or a slave drone's own."""
        if body == "pointer":
            return self.pointer_span_m
        for slave in self.slaves:
            if slave.drone == body:
                return slave.span_m
        raise KeyError(body)

    def specs(self, law: Law) -> dict[str, FormationSpec]:
        """Every slave's formation, flown by ``law``, in chain order."""
        return {s.drone: s.spec(law, self.span_of(s.master)) for s in self.slaves}

    def rates(self, law: Law) -> dict[str, float]:
        """The rates a run of ``law`` uses: mocap and control, Hz."""
        return {"mocap_hz": self.mocap_rate_hz, "control_hz": self.control_hz(law)}


def _paper_trial(
    name: str,
    reference: str,
    initial_m: float,
    toward: bool,
    yaw_offset_deg: float,
) -> Scenario:
    """Fig. 4 or Fig. 5: the drone hovers in its place, the pointer is moved by about
    ``initial_m`` (toward it or away), then the controller takes over at |T| = ``initial_m``."""
    dz = 0.1  # the pointer 0.1 m above the hovering drone: the paper's z differs at the start
    move = math.sqrt(initial_m**2 - dz**2)  # so that |T| at t = 0 is initial_m, with Tz = dz
    verb = "brought toward" if toward else "moved away from"
    return Scenario(
        name=name,
        title=f"Paper {reference.replace('fig', 'Fig. ')}: the pointer {verb} the drone",
        description=(
            f"One slave d1 holds the paper's rectangle (Lp = Lq = {LP_M} m, L = {L_M} m) "
            f"behind the pointer. It takes off in its place; the pointer is then {verb} it "
            f"by {move:.3f} m in 1 s, so that at t = 0, when the formation is assigned, "
            f"|T| = {initial_m} m ({'the slave must back away' if toward else 'it must close in'}"
            f"), 0.1 m of it in height, and θ = {-yaw_offset_deg:+.0f}° (its heading "
            f"{abs(yaw_offset_deg):.0f}° off)."
        ),
        slaves=(
            Slave(
                drone="d1",
                master="pointer",
                start_xy=(0.0, L_M),
                yaw_deg=-90.0 + yaw_offset_deg,
            ),
        ),
        pointer_start=(0.0, 0.0, TAKEOFF_ALTITUDE_M + dz),
        lead_script=f"{reference}:toward=d1,distance={move:.4f},hold=0,move=1",
        lead_s=1.0,
        duration_s=15.0,
        short_duration_s=8.0,
        goal=Goal("converge"),
        reference=reference,
        notes=(
            "The paper does not give the initial yaw error; 10° is what "
            "bench/convergence.py uses for the same trials.",
        ),
    )


#: m, the brisk master's L (the issue's: d1 1.5 m to the pointer's left).
BRISK_L_M = 1.5


def _brisk(name: str, speed: float) -> Scenario:
    """The pointer carried at a brisk walk (``services/sim/pointer.py``'s ``brisk``)."""
    pace = "a brisk walk" if speed == 1.0 else f"{speed:g} × a brisk walk"
    return Scenario(
        name=name,
        title=f"A brisk master: the pointer carried at {pace}, turned and lifted",
        description=(
            f"One slave d1 holds a rectangle {BRISK_L_M} m to the pointer's left. The pointer "
            "stays still for 14 s after the assignment (the still master: 6-14 s), then "
            f"moves like a pointer carried at {pace} (the `brisk:speed={speed:g}` script: a "
            f"sum of sines; at speed 1 speeds to about 1.9 m/s, median 0.9 m/s, yaw rates to "
            "about 1.25 rad/s, height over about 1 m) to the end."
        ),
        slaves=(
            Slave(
                drone="d1",
                master="pointer",
                start_xy=(0.0, BRISK_L_M),
                yaw_deg=-90.0,
                distance_m=BRISK_L_M,
            ),
        ),
        pointer_start=(0.0, 0.0, TAKEOFF_ALTITUDE_M),
        motion_script=f"brisk:speed={speed:g}",
        motion_delay_s=14.0,
        duration_s=54.0,
        short_duration_s=30.0,
        steady_window_s=30.0 if speed == 1.0 else 14.0,
        goal=Goal("steady_error", 0.15 if speed == 1.0 else 0.05),
        notes=(
            "The issue's goals are percentiles on the simulator's truth (|T| p50 ≤ 0.15 m, "
            "p95 ≤ 0.40 m; half speed 0.05 m, 0.10 m); this experiment's goal is the report's "
            "mean |T| from the statuses. bench.convergence gives the percentiles on the "
            "truth, beside the floor.",
        ),
    )


def _chain(n: int) -> tuple[Slave, ...]:
    """d1 behind the pointer at the origin, each next one behind the one before, along +y."""
    return tuple(
        Slave(
            drone=f"d{k}",
            master="pointer" if k == 1 else f"d{k - 1}",
            start_xy=(0.0, L_M * k),
            yaw_deg=-90.0,
        )
        for k in range(1, n + 1)
    )


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        _paper_trial("paper-fig4", "fig4", 1.0, toward=True, yaw_offset_deg=10.0),
        _paper_trial("paper-fig5", "fig5", 1.5, toward=False, yaw_offset_deg=-10.0),
        Scenario(
            name="moving-master",
            title="A moving master: the pointer on a line at 0.5 m/s",
            description=(
                "One slave d1 holds the paper's rectangle behind the pointer. 3 s after "
                "the assignment the pointer sets off along world x at a constant 0.5 m/s "
                "(sideways to the slave) and keeps going to the end."
            ),
            slaves=_chain(1),
            pointer_start=(0.0, 0.0, TAKEOFF_ALTITUDE_M),
            motion_script="line:dir=x,length=50,speed=0.5",
            motion_delay_s=3.0,
            duration_s=23.0,
            short_duration_s=12.0,
            steady_window_s=4.0,
            goal=Goal("steady_error", 0.10),
        ),
        Scenario(
            name="chain5",
            title="A chain of five behind a moving pointer",
            description=(
                "Five slaves in a chain, pointer → d1 → … → d5, each holding the paper's "
                "rectangle (L = 2.0 m) behind the one before. 3 s after the assignment the "
                "pointer sets off round a circle of radius 1 m at 0.5 m/s (counter-"
                "clockwise, keeping its heading) and keeps going to the end."
            ),
            slaves=_chain(5),
            pointer_start=(0.0, 0.0, TAKEOFF_ALTITUDE_M),
            motion_script="circle:radius=1,speed=0.5",
            motion_delay_s=3.0,
            duration_s=30.0,
            short_duration_s=15.0,
            steady_window_s=4.0,
            goal=Goal("chain_ratio", 2.0),
        ),
        _brisk("brisk-master", 1.0),
        _brisk("brisk-master-half", 0.5),
    )
}


def scenario(name: str) -> Scenario:
    """The experiment called ``name``; KeyError names the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise KeyError(f"no experiment '{name}' (known: {', '.join(SCENARIOS)})") from None
