"""Convergence of the control laws: offline on the simulator's airframe, and through real processes.

    python -m bench.convergence [--offline] [--closed-loop] [--runs 3] [--seeds 5] [--write]

(both parts unless one is named). For the ``paper`` and the ``default`` law:

* **offline** (``bench/offline.py``): the simulator's own airframe model
  (``services/sim/dynamics.py``) stepped in process, flown through the
  gateway's mapping and the AT codec: the paper's two trials (|T| = 1.0 m with
  the master come closer, 1.5 m with it gone away; Lp = Lq = 0.5 m, L = 2.0 m,
  Δ = 0.1 m, δ = 3°, the slave 10° off in yaw and 0.1 m in height), the
  default law against plants that are not its model, a master moving at
  0.5 m/s, and a chain of five behind a swinging master. Mocap at 100 Hz with
  0.5 mm of marker noise and 0.5 ms of stamp jitter; commands at 30 Hz.
* **closed loop** (``tests/support/paper_trials.py``): the same two trials
  flown by every real process (``wingman sim``, ``wingman mocap`` over NatNet,
  a gateway and a controller per drone, one router), both laws at once in one
  world, ``--runs`` times with different simulator seeds; the slaves take off,
  hover, and are assigned their formation at t = 0.

Every number comes from the truth (the plant's, or ``wingman/sim/truth``),
never from the poses the laws see. ``--write`` puts the sections in
``docs/benchmarks.md``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench._report import machine, write_section  # noqa: E402
from bench.floor import CAUSAL_HORIZON_S, STEP_S, causal_floor, floor  # noqa: E402
from bench.offline import (  # noqa: E402
    POINTER_AT,
    Trace,
    line,
    paper_spec,
    paper_start,
    run,
    still,
)
from bench.offline import Path as PointerPath  # noqa: E402
from services.report.metrics import ErrorSeries, Tolerances, compute_metrics  # noqa: E402
from services.report.reference import PAPER_REFERENCES  # noqa: E402
from services.sim.pointer import Brisk  # noqa: E402
from shared.fleet import ControlConfig, SimDynamicsConfig  # noqa: E402
from shared.geometry import goal_segment, segment_from_pose  # noqa: E402
from shared.models import FormationSpec, Law  # noqa: E402


class Noise(TypedDict):
    """The mocap noise of a run (:func:`bench.offline.run`'s arguments)."""

    noise_m: float
    jitter_ms: float


NOISE: Noise = {"noise_m": 0.0005, "jitter_ms": 0.5}
#: Both laws, the paper's first.
LAWS: tuple[Law, ...] = ("paper", "default")
#: The offline tables also fly the model-predictive law.
OFFLINE_LAWS: tuple[Law, ...] = (*LAWS, "predictive")
#: The laws flown against model error and in the brisk chain.
OURS: tuple[Law, ...] = ("default", "predictive")
OFFLINE = "## Convergence (offline, the simulator's airframe model)"
CLOSED = "## Convergence (closed loop, real processes)"
TOL = Tolerances(0.1, 3.0)
#: Run length after the assignment, s.
RUN_S = 20.0
TRIALS = ("approach", "away")
#: The paper's reference per trial (Sec. III).
PAPER = {"approach": PAPER_REFERENCES["fig4"], "away": PAPER_REFERENCES["fig5"]}


def _sine(speed: float = 0.5, period_s: float = 8.0):
    w = 2 * math.pi / period_s
    amp = speed / w
    return lambda t: ((amp * math.sin(w * t), 0.0, 1.0), 0.0)


BRISK_S = 60.0
#: The brisk runs are judged from this long after the assignment (the fade-in is 2 s).
BRISK_FROM_S = 5.0
#: The still master is judged over 6-14 s after the assignment (the issue's window).
STILL_FROM_S, STILL_S = 6.0, 14.0


def brisk_spec(law: Law) -> FormationSpec:
    """The issue's formation: d1 a rectangle 1.5 m to the pointer's left."""
    return paper_spec(law).model_copy(update={"distance_m": 1.5})


BRISK_START = ((0.0, 1.5, 1.0), -math.pi / 2)


def brisk_path(speed: float) -> PointerPath:
    """The ``brisk`` pointer script as a bench path (from :data:`POINTER_AT`)."""
    script = Brisk(POINTER_AT, 0.0, speed=speed)

    def path(t: float) -> tuple[tuple[float, float, float], float]:
        dx, dy, dz, dyaw = script.offsets(t)
        x0, y0, z0 = POINTER_AT
        return (x0 + dx, y0 + dy, z0 + dz), dyaw

    return path


def percentiles(trace: Trace, after_s: float) -> tuple[float, float, float]:
    """(|T| p50 m, |T| p95 m, |θ| p95 deg) from ``after_s`` on, on the truth."""
    t = np.asarray(trace.t)
    keep = t >= after_s
    d = np.asarray(trace.distance)[keep]
    th = np.degrees(np.abs(np.asarray(trace.theta)[keep]))
    return float(np.percentile(d, 50)), float(np.percentile(d, 95)), float(np.percentile(th, 95))


def brisk_floor(speed: float) -> tuple[float, float, float]:
    """The floor's (|T| p50, p95 m, |θ| p95 deg) on the brisk path (``bench/floor.py``)."""
    path = brisk_path(speed)
    shape = brisk_spec("default").geometry
    t = np.arange(0.0, BRISK_S + 1e-9, STEP_S)
    goals, yaws = [], []
    for x in t:
        pos, yaw = path(float(x))
        goals.append(goal_segment(segment_from_pose(pos, yaw, 0.5, "+x"), shape).mean(axis=0))
        yaws.append(yaw)
    p50, p95, th95 = floor(t, np.array(goals), np.array(yaws)).percentiles(BRISK_FROM_S)
    return p50, p95, math.degrees(th95)


#: The laws' control rate, Hz (the causal floor re-plans at it).
CONTROL_HZ = ControlConfig().control_rate_hz
#: The causal floors' predictions: (label, the master's acceleration's fade, s;
#: 0: none, inf: held).
CAUSAL_PREDICTIONS = (("constant velocity", 0.0), ("constant acceleration", math.inf))
#: Preview handed to the causal floor (the master's true future), s.
PREVIEWS_S = (0.25, 0.5, 1.0)


def brisk_causal_floor(
    speed: float, accel_fade_s: float, preview_s: float = 0.0
) -> tuple[float, float, float]:
    """The causal floor's (|T| p50, p95 m, |θ| p95 deg) on the brisk path.

    Re-solved at the laws' control rate (30 Hz) from the master's past poses
    (``bench.floor.causal_floor``).
    """
    path = brisk_path(speed)
    shape = brisk_spec("default").geometry
    t = np.arange(0.0, BRISK_S + 1e-9, 1.0 / CONTROL_HZ)
    poses = [path(float(x)) for x in t]
    master = np.array([p for p, _ in poses])
    yaws = np.array([y for _, y in poses])
    at = np.array(POINTER_AT)
    offset = goal_segment(segment_from_pose(at, 0.0, 0.5, "+x"), shape).mean(axis=0) - at
    result = causal_floor(t, master, yaws, offset, accel_fade_s=accel_fade_s, preview_s=preview_s)
    p50, p95, th95 = result.percentiles(BRISK_FROM_S)
    return p50, p95, math.degrees(th95)


def _fmt(x: float | None, unit: str = "s") -> str:
    return "never" if x is None else f"{x:.2f} {unit}"


# ------------------------------------------------------------------ one trial's numbers


@dataclass(frozen=True)
class TrialNumbers:
    """One slave's run, on the truth.

    Attributes:
        initial_m: |T| at t = 0, m.
        reached_s: first time |T| ≤ Δ and |θ| ≤ δ (the paper's stop condition), s.
        translation_s: first time |T| ≤ Δ, s.
        yaw_s: first time |θ| ≤ δ, s.
        settled_s: in band from then to the end of the run, s (None: not by the end).
        overshoot_m: farthest past the goal along the initial error, until 1 s after
            the law first hovers, m.
        steady_m: mean |T| over the last 2 s, m.
    """

    initial_m: float
    reached_s: float | None
    translation_s: float | None
    yaw_s: float | None
    settled_s: float | None
    overshoot_m: float
    steady_m: float


def numbers(trace: Trace) -> TrialNumbers:
    """The numbers of one slave's trace (times since the assignment)."""
    t = np.asarray(trace.t)
    d = np.asarray(trace.distance)
    th = np.abs(np.asarray(trace.theta))

    def first(ok: np.ndarray) -> float | None:
        idx = np.flatnonzero(ok)
        return float(t[idx[0]]) if idx.size else None

    in_t, in_y = d <= TOL.position_m, th <= TOL.yaw_rad
    series = ErrorSeries.of(t, d, np.asarray(trace.theta), np.asarray(trace.translation))
    m = compute_metrics(series, TOL, steady_window_s=2.0)
    return TrialNumbers(
        initial_m=float(d[0]),
        reached_s=first(in_t & in_y),
        translation_s=first(in_t),
        yaw_s=first(in_y),
        settled_s=m.time_to_converge_s,
        overshoot_m=trace.overshoot(),
        steady_m=float(m.steady_error_mean_m or 0.0),
    )


def _spread(values: Sequence[float | None], unit: str, digits: int = 2) -> str:
    """Median (worst) of several runs; a None is 'never' and the worst."""
    ok = sorted(v for v in values if v is not None)
    if not ok:
        return "never"
    median = ok[len(ok) // 2]
    worst = "never" if len(ok) < len(values) else f"{ok[-1]:.{digits}f}"
    if len(values) == 1:
        return f"{median:.{digits}f} {unit}"
    return f"{median:.{digits}f} ({worst}) {unit}"


def _paper(which: str) -> str:
    ref = PAPER[which]
    if ref.time_to_converge_s is not None:
        return f"{ref.time_to_converge_s:g} s"
    return f"{ref.translation_converge_s:g} s / {ref.yaw_converge_s:g} s"


TRIAL_HEADER = [
    "| law | trial | \\|T\\| at 0 | reached Δ and δ | \\|T\\| ≤ Δ | \\|θ\\| ≤ δ | settled "
    "| overshoot | steady \\|T\\| | paper |",
    "|---|---|---|---|---|---|---|---|---|---|",
]


def _range(values: Sequence[float], unit: str) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.2f} {unit}" if hi - lo < 0.005 else f"{lo:.2f}–{hi:.2f} {unit}"


def trial_row(law: str, which: str, runs: Sequence[TrialNumbers]) -> str:
    return (
        f"| {law} | {which} | {_range([r.initial_m for r in runs], 'm')} "
        f"| {_spread([r.reached_s for r in runs], 's')} "
        f"| {_spread([r.translation_s for r in runs], 's')} "
        f"| {_spread([r.yaw_s for r in runs], 's')} "
        f"| {_spread([r.settled_s for r in runs], 's')} "
        f"| {_spread([r.overshoot_m for r in runs], 'm', 3)} "
        f"| {_spread([r.steady_m for r in runs], 'm', 3)} | {_paper(which)} |"
    )


# ------------------------------------------------------------------ offline


def offline_trials(seeds: range) -> list[str]:
    rows = []
    for law in OFFLINE_LAWS:
        for which in TRIALS:
            runs = []
            for seed in seeds:
                (s,) = run(
                    [paper_spec(law)], [paper_start(which)], still(), RUN_S, seed=seed, **NOISE
                )
                runs.append(numbers(s.trace))
            rows.append(trial_row(law, which, runs))
    return rows


def model_error() -> list[str]:
    rows = []
    cases = {
        "dead time 130 ms": ({"dead_time_ms": 130.0}, (0.0, 0.0)),
        "tilt 0.18 rad, drag 1.4 s": ({"euler_angle_max_rad": 0.18, "drag_tau_s": 1.4}, (0, 0)),
        "tilt 0.24 rad, drag 2.2 s": ({"euler_angle_max_rad": 0.24, "drag_tau_s": 2.2}, (0, 0)),
        "move bias 0.1 m/s²": ({}, (0.1, -0.1)),
    }
    for law, (name, (changes, bias)) in itertools.product(OURS, cases.items()):
        cells = []
        dynamics = SimDynamicsConfig(**changes)
        for which in TRIALS:
            (s,) = run(
                [paper_spec(law)],
                [paper_start(which)],
                still(),
                10.0,
                dynamics=dynamics,
                move_bias_mps2=bias,
            )
            cells.append(f"{_fmt(s.trace.converged_at())}, {s.trace.overshoot():.3f} m")
        (s,) = run(
            [brisk_spec(law)],
            [BRISK_START],
            still(),
            STILL_S,
            dynamics=dynamics,
            move_bias_mps2=bias,
            **NOISE,
        )
        _, p95, th95 = percentiles(s.trace, STILL_FROM_S)
        cells.append(f"{p95:.3f} m, {th95:.2f}°")
        for speed in (1.0, 0.5):
            (s,) = run(
                [brisk_spec(law)],
                [BRISK_START],
                brisk_path(speed),
                BRISK_S,
                dynamics=dynamics,
                move_bias_mps2=bias,
                **NOISE,
            )
            p50, p95, _ = percentiles(s.trace, BRISK_FROM_S)
            cells.append(f"{p50:.3f} / {p95:.3f} m")
        rows.append(f"| {law} | {name} | {' | '.join(cells)} |")
    return rows


def moving() -> list[str]:
    rows = []
    for law in OFFLINE_LAWS:
        (s,) = run(
            [paper_spec(law)],
            [((0.0, 2.0, 1.0), -math.pi / 2)],
            line((0.5, 0.0, 0.0), after_s=1.0),
            14.0,
            **NOISE,
        )
        rows.append(
            f"| {law} | {s.trace.mean_distance_after(6.0):.3f} m | "
            f"{s.trace.max_distance_after(6.0):.3f} m |"
        )
    return rows


def still_master() -> list[str]:
    rows = []
    for law in OFFLINE_LAWS:
        (s,) = run([brisk_spec(law)], [BRISK_START], still(), STILL_S, seed=1, **NOISE)
        p50, p95, th95 = percentiles(s.trace, STILL_FROM_S)
        hovering = sum(1 for t, h in zip(s.trace.t, s.trace.hover, strict=True) if t >= 6 and h)
        share = hovering / sum(1 for t in s.trace.t if t >= 6)
        rows.append(
            f"| {law} | {p50:.3f} m | {p95:.3f} m | {th95:.2f}° | {share:.0%} "
            f"| {s.trace.switches()} |"
        )
    return rows


def brisk() -> list[str]:
    rows = []
    for speed in (1.0, 0.5):
        f50, f95, _ = brisk_floor(speed)
        floors = [f"{f50:.3f} / {f95:.3f} m"]
        for _, fade in CAUSAL_PREDICTIONS:
            c50, c95, _ = brisk_causal_floor(speed, fade)
            floors.append(f"{c50:.3f} / {c95:.3f} m")
        for law in OFFLINE_LAWS:
            (s,) = run(
                [brisk_spec(law)], [BRISK_START], brisk_path(speed), BRISK_S, seed=1, **NOISE
            )
            p50, p95, th95 = percentiles(s.trace, BRISK_FROM_S)
            rows.append(
                f"| {speed:g} | {law} | {p50:.3f} m | {p95:.3f} m | {th95:.2f}° "
                f"| {' | '.join(floors)} |"
            )
    return rows


def brisk_preview(speed: float = 1.0) -> list[str]:
    rows = []
    for preview in (0.0, *PREVIEWS_S):
        cells = []
        for _, fade in CAUSAL_PREDICTIONS:
            p50, p95, _ = brisk_causal_floor(speed, fade, preview)
            cells.append(f"{p50:.3f} / {p95:.3f} m")
        rows.append(f"| {preview:g} s | {' | '.join(cells)} |")
    return rows


#: The brisk chain's run, s.
CHAIN_S = 40.0


def chain_floors(k: int, speed: float) -> str:
    """The floor and the causal floor (held acceleration) of the brisk chain's k-th slave.

    Its goal as if every drone before it were on its own: ``1.5·k`` m to the
    pointer's left, turning with it. Cells "p50 / p95 m | p50 / p95 m".
    """
    path = brisk_path(speed)
    offset = np.array([0.0, 1.5 * k, 0.0])
    cells = []
    for step, solve in ((STEP_S, "floor"), (1.0 / CONTROL_HZ, "causal")):
        t = np.arange(0.0, CHAIN_S + 1e-9, step)
        poses = [path(float(x)) for x in t]
        master = np.array([p for p, _ in poses])
        yaws = np.array([y for _, y in poses])
        if solve == "floor":
            c, sn = np.cos(yaws), np.sin(yaws)
            goal = master + np.stack([-sn * offset[1], c * offset[1], 0.0 * c], axis=1)
            p50, p95, _ = floor(t, goal, yaws).percentiles(BRISK_FROM_S)
        else:
            p50, p95, _ = causal_floor(t, master, yaws, offset, accel_fade_s=math.inf).percentiles(
                BRISK_FROM_S
            )
        cells.append(f"{p50:.3f} / {p95:.3f} m")
    return " | ".join(cells)


def brisk_chain(n: int = 5, speed: float = 0.5) -> list[str]:
    starts = [((0.0, 1.5 * (k + 1), 1.0), -math.pi / 2) for k in range(n)]
    floors = [chain_floors(k + 1, speed) for k in range(n)]
    rows = []
    for law in OURS:
        slaves = run([brisk_spec(law)] * n, starts, brisk_path(speed), CHAIN_S, seed=3, **NOISE)
        rows += [
            f"| {law} | {k + 1} | {percentiles(s.trace, BRISK_FROM_S)[0]:.3f} m "
            f"| {percentiles(s.trace, BRISK_FROM_S)[1]:.3f} m | {floors[k]} |"
            for k, s in enumerate(slaves)
        ]
    return rows


def chain(n: int = 5) -> list[str]:
    starts = [((0.0, 2.0 * (k + 1), 1.0), -math.pi / 2) for k in range(n)]
    slaves = run([paper_spec("default")] * n, starts, _sine(), 24.0, seed=3, **NOISE)
    return [
        f"| {k + 1} | {s.trace.mean_distance_after(12.0):.3f} m | "
        f"{s.trace.max_distance_after(12.0):.3f} m |"
        for k, s in enumerate(slaves)
    ]


DEFINITIONS = (
    "Times from the start (t = 0) on the truth, Δ = 0.1 m, δ = 3°: *reached* = the first "
    "sample with \\|T\\| ≤ Δ and \\|θ\\| ≤ δ (the paper's stop condition); *\\|T\\| ≤ Δ*, "
    "*\\|θ\\| ≤ δ* = the first sample in each band alone (the paper's Fig. 5 gives them "
    "apart: 4 s and about 6 s); *settled* = in both bands from then to the end of the "
    f"{RUN_S:g} s run (`services/report/metrics.py`); *overshoot* = farthest past the goal "
    "along the initial error, until 1 s after the law first hovers; *steady* = mean "
    "\\|T\\| over the last 2 s. The paper's law is latched: it hovers once inside Δ/δ and "
    "re-engages only past 1.5 Δ or 1.5 δ; it enters the band at speed (Eq. 8 has no "
    "damping), so it overshoots and comes back, and it may end hovering between Δ and "
    "1.5 Δ, 'settled' never. Paper: the times its Sec. III reports (Fig. 4: 6 s; Fig. 5: "
    "4 s translation, about 6 s yaw)."
)


def offline_section(seeds: int) -> str:
    return "\n".join(
        [
            "Each law through the paper's two trials (the slave also 10° off in yaw and "
            "0.1 m in height), on the simulator's airframe stepped in process "
            "(`bench/offline.py`: the gateway's PCMD mapping and the AT codec's float32 "
            "between law and airframe); mocap at 100 Hz with 0.5 mm marker noise and 0.5 ms "
            "stamp jitter, commands at 30 Hz, every number from the airframe's truth. "
            f"{seeds} seeds each: median (worst); \\|T\\| at 0: the range.",
            "",
            DEFINITIONS,
            "",
            *TRIAL_HEADER,
            *offline_trials(range(seeds)),
            "",
            "The still master (the issue's: d1 1.5 m to the pointer's left, L = 1.5 m, "
            "starting on its goal; \\|T\\| and \\|θ\\| on the truth from 6 to 14 s after "
            "the assignment; share of that time hovering, and move/hover switches):",
            "",
            "| law | \\|T\\| p50 | \\|T\\| p95 | \\|θ\\| p95 | hovering | switches |",
            "|---|---|---|---|---|---|",
            *still_master(),
            "",
            "The brisk master (the same formation; the pointer on `brisk:speed=S`, "
            "`services/sim/pointer.py`: at S = 1 speeds to about 1.9 m/s, median 0.9 m/s, yaw "
            "rates to about 1.25 rad/s, height over about 1 m; S = 0.5 the same path at half "
            f"the speed), {BRISK_S:g} s, judged on the truth from {BRISK_FROM_S:g} s on. "
            "*Floor*: the best the airframe allows on the same goal trajectory "
            "(`bench/floor.py`: an offline least-squares optimal control over the "
            "discretised airframe model with its tilt box, climb-rate and yaw-rate limits, "
            "lags and drag, knowing the whole trajectory in advance, solved by ADMM; with "
            "that preview the dead time costs nothing, so the gap to it includes the "
            "dead time's prediction; its \\|θ\\| p95 is under 0.01°). *Causal floor*: the "
            "same problem re-solved at every 30 Hz control step over a "
            f"{CAUSAL_HORIZON_S:g} s horizon knowing only the master's past (its true poses, "
            "no noise), extrapolated at constant velocity and turn rate, or at constant "
            "acceleration and turn-rate change (the predictive law's prediction); the true "
            "airframe model, its state known exactly, the dead time "
            "predicted by replaying the references in flight (`bench.floor.causal_floor`). "
            "What a law loses to its causal floor is the law's; what the causal floor loses "
            "to the floor is the prediction's:",
            "",
            "| S | law | \\|T\\| p50 | \\|T\\| p95 | \\|θ\\| p95 | floor p50 / p95 "
            "| causal floor, constant velocity | causal floor, constant acceleration |",
            "|---|---|---|---|---|---|---|---|",
            *brisk(),
            "",
            "How much foresight the brisk goal needs at S = 1: the causal floor handed the "
            "master's true future that far ahead (extrapolated from there on), "
            "\\|T\\| p50 / p95:",
            "",
            "| preview | constant velocity | constant acceleration |",
            "|---|---|---|",
            *brisk_preview(),
            "",
            "Our laws against a plant that is not their model: the paper's trials "
            "(settled, overshoot), the still master (\\|T\\| p95, \\|θ\\| p95) and the "
            "brisk master at S = 1 and S = 0.5 (\\|T\\| p50 / p95), measured as above:",
            "",
            "| law | plant | approach | away | still | brisk S = 1 | brisk S = 0.5 |",
            "|---|---|---|---|---|---|---|",
            *model_error(),
            "",
            "Following a master at 0.5 m/s (\\|T\\| from 5 s after it set off):",
            "",
            "| law | mean | max |",
            "|---|---|---|",
            *moving(),
            "",
            "A chain of five behind a master swinging at up to 0.5 m/s (period 8 s), "
            "default law, \\|T\\| of each slave to its own master from 12 s on:",
            "",
            "| slave | mean | max |",
            "|---|---|---|",
            *chain(),
            "",
            "A chain of five behind the brisk master at S = 0.5 (each 1.5 m to the left of "
            "the one before), our laws, \\|T\\| of each slave to its own master from "
            f"{BRISK_FROM_S:g} s on (a turn of the pointer swings the far slaves round a radius "
            "of up to 7.5 m). *Floor* and *causal floor* (held acceleration) of each slave's "
            "goal as if every drone before it were on its own (1.5 m × its place to the "
            "pointer's left, turning with it: slave 5's moves at up to 5 m/s): the goal "
            "of the last slave's error within twice the first's is below the floor:",
            "",
            "| law | slave | p50 | p95 | floor p50 / p95 | causal floor p50 / p95 |",
            "|---|---|---|---|---|---|",
            *brisk_chain(),
        ]
    )


# ------------------------------------------------------------------ closed loop


def closed_loop_run(seed: int, tmp: Path) -> dict[str, TrialNumbers]:
    """One world of the paper's trials (both laws), flown for RUN_S after the assignment."""
    from tests.support.paper_trials import SLAVES, spec, world_layout
    from tests.support.procs import router
    from tests.support.world import World

    drones, bodies = world_layout()
    with router(tmp) as endpoint, World(tmp, endpoint, drones, bodies, seed=seed) as w:
        w.take_off()
        for ident, trial, side, law in SLAVES:
            w.assign(ident, spec(trial, side, law))
        ids = [s[0] for s in SLAVES]

        def done() -> bool:
            return all(
                (got := w.samples(d)) and (got[-1].stamp_ns - w.assigned_at(d)) / 1e9 >= RUN_S
                for d in ids
            )

        w.wait(done, RUN_S + 30, f"{RUN_S:g} s of flight")
        out = {}
        for ident, trial, _side, law in SLAVES:
            t0 = w.assigned_at(ident)
            trace = Trace()
            moved = False  # the hover before the law's first move is the take-off's
            for s in w.samples(ident):
                if (s.stamp_ns - t0) / 1e9 > RUN_S:
                    break
                moved = moved or not s.hover
                trace.t.append((s.stamp_ns - t0) / 1e9)
                trace.distance.append(s.error.distance_m)
                trace.theta.append(s.error.theta)
                trace.translation.append(np.array(s.error.translation))
                trace.hover.append(s.hover and moved)
            out[f"{law}/{trial}"] = numbers(trace)
        return out


def closed_section(runs: int) -> str:
    results: list[dict[str, TrialNumbers]] = []
    for seed in range(runs):
        with tempfile.TemporaryDirectory(prefix="bench-convergence-") as tmp:
            results.append(closed_loop_run(seed, Path(tmp)))
        print(f"closed-loop run {seed + 1}/{runs} done", file=sys.stderr)
    rows = [
        trial_row(law, which, [r[f"{law}/{which}"] for r in results])
        for law in LAWS
        for which in TRIALS
    ]
    return "\n".join(
        [
            "The paper's two trials through every real process (`tests/support/paper_trials.py`: "
            "`wingman sim` with four drones and two still masters, `wingman mocap` over NatNet "
            "at 100 Hz, one gateway and one controller per drone, one router): the Fig. 4 start "
            "(\\|T\\| = 1.0 m) behind a master heading 135°, the Fig. 5 start (\\|T\\| = 1.5 m) "
            "behind one heading -45°, each trial flown by the paper's law on one side and the "
            "default law on the other, all four at once; each slave takes off, hovers, and is "
            "given its formation at t = 0 (\\|T\\| at 0 is the truth then: the take-off leaves "
            "the height a few cm off). Judged on `wingman/sim/truth` (50 Hz), with the hover "
            "flag the simulator's firmware executed. "
            f"{runs} runs (simulator seeds 0-{runs - 1}): median (worst); \\|T\\| at 0: the range.",
            "",
            DEFINITIONS,
            "",
            *TRIAL_HEADER,
            *rows,
        ]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.convergence", description=__doc__)
    parser.add_argument("--offline", action="store_true", help="the offline part only")
    parser.add_argument("--closed-loop", action="store_true", help="the closed-loop part only")
    parser.add_argument("--seeds", type=int, default=5, help="offline seeds per trial")
    parser.add_argument("--runs", type=int, default=3, help="closed-loop worlds")
    parser.add_argument("--write", action="store_true", help="write the sections to docs")
    args = parser.parse_args(argv)
    both = not (args.offline or args.closed_loop)
    where = machine()
    shown = " ".join(argv) if argv is not None else " ".join(sys.argv[1:])
    command = f"python -m bench.convergence {shown}".strip()
    if both or args.offline:
        body = offline_section(args.seeds)
        print(f"{OFFLINE}\n\n{body}\n")
        if args.write:
            write_section(OFFLINE, command, where, body)
    if both or args.closed_loop:
        body = closed_section(args.runs)
        print(f"{CLOSED}\n\n{body}\n")
        if args.write:
            write_section(CLOSED, command, where, body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
