"""Tests of the control laws in closed loop on the simulator's airframe, offline (bench.offline).

The plant is the simulator's own model (``services/sim/dynamics.py``), stepped
in process; every metric is taken from its truth, never from the (noisy) poses
the laws see.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.offline import Path, line, paper_spec, paper_start, run, still
from services.controller.tracker import DRONE_MASTER_MOVING_MPS, DRONE_MASTER_STILL_MPS, drone_share
from shared.errors import GeometryError
from shared.fleet import SimDynamicsConfig
from shared.geometry import FormationError
from shared.laws.default import DefaultLaw, DefaultParams
from shared.laws.latched import LatchedPaperLaw
from shared.laws.paper import Tolerance

DEG3 = math.radians(3.0)
RUNS = ["approach", "away"]


def sine(speed: float = 0.5, period_s: float = 8.0, heading: float = 0.0) -> Path:
    """The pointer swinging back and forth along ``heading``, at most ``speed`` m/s."""
    w = 2 * math.pi / period_s
    amp = speed / w

    def path(t: float) -> tuple[tuple[float, float, float], float]:
        s = amp * math.sin(w * t)
        return ((s * math.cos(heading), s * math.sin(heading), 1.0), 0.0)

    return path


def error_at(t_body: list[float], theta: float = 0.0) -> FormationError:
    """A hand-built error: slave yaw 0, so world T = body T."""
    t = np.array(t_body, dtype=float)
    return FormationError(
        goal=np.zeros((2, 3)),
        translation=t,
        distance_m=float(np.linalg.norm(t)),
        theta=theta,
        master_heading=0.0,
        slave_yaw=0.0,
        translation_body=t,
    )


# ------------------------------------------------------------------ the paper's trials


@pytest.mark.parametrize("which", RUNS)
def test_paper_law_converges_in_the_papers_trials(which: str) -> None:
    (s,) = run([paper_spec("paper")], [paper_start(which)], still(), 15.0)
    tr = s.trace
    reached = next(
        (
            t
            for t, d, th in zip(tr.t, tr.distance, tr.theta, strict=True)
            if d <= 0.1 and abs(th) <= DEG3
        ),
        None,
    )
    assert reached is not None, "the paper's law never reached Δ and δ"
    assert tr.hover[-1], "the paper's law ends converged (hovering)"
    assert tr.distance[-1] <= 0.15 + 0.01  # its re-engage band


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("which", RUNS)
def test_default_law_converges_within_3_s_without_overshoot(which: str, seed: int) -> None:
    yaw = {0: 10.0, 1: 30.0, 2: -20.0}[seed]
    (s,) = run(
        [paper_spec("default")],
        [paper_start(which, yaw_offset_deg=yaw)],
        still(),
        10.0,
        noise_m=0.0005,
        jitter_ms=0.5,
        seed=seed,
    )
    tr = s.trace
    at = tr.converged_at()
    assert at is not None and at <= 3.0, f"converged (and held) at {at} s"
    assert tr.overshoot() <= 0.15
    assert tr.overshoot(settle_s=None) <= 0.15
    # It never hovers: it keeps controlling inside the band, where the hover's
    # drift (up to 0.03 m/s) would walk it back out.
    assert not any(tr.hover)
    steady = [d for t, d in zip(tr.t, tr.distance, strict=True) if t >= 5.0]
    assert float(np.percentile(steady, 95)) <= 0.03


def test_default_law_holds_still_behind_a_still_master() -> None:
    """The issue's still master: d1 at its goal, L = 1.5 m, left; no sawtooth."""
    spec = paper_spec("default").model_copy(update={"distance_m": 1.5})
    (s,) = run(
        [spec], [((0.0, 1.5, 1.0), -math.pi / 2)], still(), 14.0, noise_m=0.0005, jitter_ms=0.5
    )
    tr = s.trace
    d = [x for t, x in zip(tr.t, tr.distance, strict=True) if t >= 6.0]
    th = [abs(x) for t, x in zip(tr.t, tr.theta, strict=True) if t >= 6.0]
    assert float(np.percentile(d, 95)) <= 0.03
    assert math.degrees(float(np.percentile(th, 95))) <= 1.0
    assert not any(tr.hover)


@pytest.mark.parametrize(
    ("changes", "bias"),
    [
        ({"dead_time_ms": 130.0}, (0.0, 0.0)),
        ({"euler_angle_max_rad": 0.18, "drag_tau_s": 1.4}, (0.0, 0.0)),
        ({"euler_angle_max_rad": 0.24, "drag_tau_s": 2.2}, (0.0, 0.0)),
        ({}, (0.1, -0.1)),
    ],
    ids=["dead-time+30ms", "weaker", "stronger", "biased"],
)
@pytest.mark.parametrize("which", RUNS)
def test_default_law_is_robust_to_model_error(
    which: str, changes: dict[str, float], bias: tuple[float, float]
) -> None:
    (s,) = run(
        [paper_spec("default")],
        [paper_start(which)],
        still(),
        10.0,
        dynamics=SimDynamicsConfig(**changes),
        move_bias_mps2=bias,
    )
    at = s.trace.converged_at()
    assert at is not None and at <= 3.5
    assert s.trace.overshoot() <= 0.15


# ------------------------------------------------------------------ a moving master


@pytest.mark.parametrize("heading_deg", [0, 90, 225])
def test_default_law_follows_a_master_at_half_a_metre_a_second(heading_deg: int) -> None:
    h = math.radians(heading_deg)
    path = line((0.5 * math.cos(h), 0.5 * math.sin(h), 0.0), after_s=1.0)
    (s,) = run(
        [paper_spec("default")],
        [((0.0, 2.0, 1.0), -math.pi / 2)],
        path,
        12.0,
        noise_m=0.0005,
        jitter_ms=0.5,
        seed=heading_deg,
    )
    assert s.trace.max_distance_after(5.0) <= 0.10
    # While the master moves the slave never hovers.
    assert not any(hv for t, hv in zip(s.trace.t, s.trace.hover, strict=True) if t > 2.0)


def test_default_law_follows_with_a_move_bias() -> None:
    path = line((0.5, 0.0, 0.0), after_s=1.0)
    (s,) = run(
        [paper_spec("default")],
        [((0.0, 2.0, 1.0), -math.pi / 2)],
        path,
        14.0,
        move_bias_mps2=(0.08, 0.08),
    )
    assert s.trace.mean_distance_after(8.0) <= 0.05


def test_paper_law_lags_a_moving_master() -> None:
    path = line((0.5, 0.0, 0.0), after_s=1.0)
    (s,) = run([paper_spec("paper")], [((0.0, 2.0, 1.0), -math.pi / 2)], path, 12.0)
    assert s.trace.mean_distance_after(6.0) > 0.2  # what the default law fixes


# ------------------------------------------------------------------ chains


def test_chain_of_five_does_not_amplify_errors() -> None:
    n = 5
    starts = [((0.0, 2.0 * (k + 1), 1.0), -math.pi / 2) for k in range(n)]
    # The master swings at up to 0.5 m/s: every slave has a real tracking
    # error, and the chain must not amplify it much from link to link.
    slaves = run([paper_spec("default")] * n, starts, sine(), 24.0, noise_m=0.0005, seed=3)
    means = [s.trace.mean_distance_after(12.0) for s in slaves]
    maxes = [s.trace.max_distance_after(12.0) for s in slaves]
    assert means[-1] <= 2.0 * means[0], means
    # The worst single sample grows faster than the mean: 0.042 m for the first,
    # 0.122 m for the fifth here (the law before the brisk-master work: 0.055 m and
    # 0.118 m; the first slave improved, the fifth did not get worse).
    assert maxes[-1] <= 0.13, maxes
    assert maxes[0] <= 0.10


def test_a_long_chain_behind_a_still_master_does_not_grow() -> None:
    """A still drone's motion is its own corrections: fed forward whole, they doubled at
    each link (a chain of 8: |T| p95 0.005 m at the first slave, 0.26 m at the last).
    With a loaded host's 4 ms of stamp jitter, gated on the unsmoothed speed: 0.16 m."""
    n = 8
    starts = [((0.0, 1.5 * (k + 1), 1.0), -math.pi / 2) for k in range(n)]
    spec = paper_spec("default").model_copy(update={"distance_m": 1.5})
    slaves = run(
        [spec] * n, starts, still(), 20.0, mocap_hz=120, noise_m=0.0005, jitter_ms=4.0, seed=3
    )
    p95 = [
        float(
            np.percentile(
                [d for t, d in zip(s.trace.t, s.trace.distance, strict=True) if t >= 8], 95
            )
        )
        for s in slaves
    ]
    assert p95[0] <= 0.03, p95
    assert p95[-1] <= 0.04 and p95[-1] <= 2.0 * p95[0], p95


def test_a_drone_masters_motion_is_fed_forward_only_once_it_moves() -> None:
    assert drone_share(0.0) == 0.0
    assert drone_share(DRONE_MASTER_STILL_MPS) == 0.0
    assert drone_share((DRONE_MASTER_STILL_MPS + DRONE_MASTER_MOVING_MPS) / 2) == pytest.approx(0.5)
    assert drone_share(DRONE_MASTER_MOVING_MPS) == 1.0
    assert drone_share(2.0) == 1.0


def test_chain_of_five_behind_a_steady_master() -> None:
    n = 5
    starts = [((0.0, 2.0 * (k + 1), 1.0), -math.pi / 2) for k in range(n)]
    slaves = run([paper_spec("default")] * n, starts, line((0.5, 0.0, 0.0), after_s=1.0), 14.0)
    assert all(s.trace.max_distance_after(7.0) <= 0.10 for s in slaves)


# ------------------------------------------------------------------ the law itself


def test_keeps_controlling_inside_the_band() -> None:
    law = DefaultLaw()
    zero = np.zeros(3)
    for x in (0.03, 0.0, -0.02):
        u, conv = law.step(error_at([x, 0.0, 0.0]), zero, zero, 0.033)
        assert not conv and not law.converged
        if x:
            assert math.copysign(1, u[0]) == math.copysign(1, x)


def test_the_goals_acceleration_is_fed_forward() -> None:
    zero = np.zeros(3)
    still_goal, _ = DefaultLaw().step(error_at([0.0, 0.0, 0.0]), zero, zero, 0.0)
    accelerating, _ = DefaultLaw().step(
        error_at([0.0, 0.0, 0.0]), zero, zero, 0.0, 0.0, np.array([1.0, 0.0, 0.0])
    )
    assert accelerating[0] > still_goal[0] + 0.2


def test_the_tilt_limit_is_a_box_and_the_integral_holds_at_it() -> None:
    law = DefaultLaw()
    zero = np.zeros(3)
    u, _ = law.step(error_at([3.0, 3.0, 0.0]), zero, zero, 0.0)
    assert u[0] == pytest.approx(u[1]) and u[0] > 0.9  # the diagonal, both axes near full
    # Saturated within the integral's zone (a goal accelerating away): no wind-up.
    for _ in range(100):
        law.step(error_at([0.2, 0.0, 0.0]), zero, zero, 0.033, 0.0, np.array([5.0, 0.0, 0.0]))
    assert law._integral == (0.0, 0.0, 0.0)


def test_never_converges_while_the_goal_moves() -> None:
    law = DefaultLaw()
    u, conv = law.step(error_at([0.0, 0.0, 0.0]), np.array([0.3, 0, 0]), np.array([0.3, 0, 0]), 0.0)
    assert not conv
    assert u[0] > 0  # the feed-forward holds the pace


def test_commands_are_bounded_and_point_the_right_way() -> None:
    law = DefaultLaw()
    zero = np.zeros(3)
    for t_body, theta in [
        ([5.0, 0, 0], 0.0),
        ([0, -5.0, 0], 0.0),
        ([0, 0, 3.0], 0.0),
        ([0.3, 0, 0], 2.0),
    ]:
        law.reset()
        u, _ = law.step(error_at(t_body, theta), zero, zero, 0.0)
        assert np.all(np.abs(u) <= 1.0) and np.all(np.isfinite(u))
        axis = int(np.argmax(np.abs(t_body)))
        assert math.copysign(1, u[axis]) == math.copysign(1, t_body[axis])
        if theta:
            assert u[3] > 0


def test_integral_is_clamped() -> None:
    p = DefaultParams()
    law = DefaultLaw(p)
    zero = np.zeros(3)
    for _ in range(3000):
        law.step(error_at([0.2, 0.0, 0.0]), zero, zero, 0.033)
    assert math.hypot(*law._integral) * p.ki <= p.integral_limit_mps + 1e-9
    # Far from the goal the integral is dropped.
    law.step(error_at([1.0, 0.0, 0.0]), zero, zero, 0.033)
    assert law._integral == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_input_raises(bad: float) -> None:
    law = DefaultLaw()
    with pytest.raises(GeometryError):
        law.step(error_at([0.2, 0.0, 0.0]), np.array([bad, 0, 0]), np.zeros(3), 0.03)
    with pytest.raises(GeometryError):
        law.step(error_at([0.2, 0.0, 0.0]), np.zeros(3), np.zeros(3), bad)


@pytest.mark.parametrize("kw", [{"kp": -1.0}, {"kv": math.nan}, {"brake_mps2": -0.5}, {"ki": "x"}])
def test_bad_params(kw: dict) -> None:
    with pytest.raises(GeometryError):
        DefaultParams(**kw)


def test_latched_paper_law_reengages_at_one_and_a_half_deltas() -> None:
    law = LatchedPaperLaw(tolerance=Tolerance(0.1, DEG3))
    u, conv = law.step(error_at([0.09, 0, 0]))
    assert conv and not np.any(u)
    assert law.step(error_at([0.14, 0, 0]))[1]
    assert law.step(error_at([0.0, 0, 0], theta=math.radians(4.0)))[1]
    u, conv = law.step(error_at([0.16, 0, 0]))
    assert not conv and u[0] == pytest.approx(0.5 * 0.16)
    assert not law.step(error_at([0.14, 0, 0]))[1]
    law.reset()
    assert not law.converged
    with pytest.raises(GeometryError):
        LatchedPaperLaw(reengage=0.5)
