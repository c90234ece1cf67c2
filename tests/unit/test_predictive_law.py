"""Tests of the ``predictive`` law (shared/laws/predictive.py): unit cases, and closed
loop on the simulator's airframe, offline (bench.offline), judged on the truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.offline import line, paper_spec, paper_start, run, still
from services.controller.tracker import make_law
from shared.airframe import Airframe
from shared.errors import GeometryError
from shared.fleet import ControlConfig
from shared.laws.predictive import PredictiveLaw, PredictiveParams
from tests.unit.test_default_law import error_at

ZERO = np.zeros(3)


@pytest.mark.parametrize("which", ["approach", "away"])
def test_converges_in_the_papers_trials_within_3_s_without_overshoot(which: str) -> None:
    (s,) = run(
        [paper_spec("default")],
        [paper_start(which, yaw_offset_deg=10.0)],
        still(),
        10.0,
        laws=[PredictiveLaw()],
        noise_m=0.0005,
        jitter_ms=0.5,
    )
    tr = s.trace
    at = tr.converged_at()
    assert at is not None and at <= 3.0, f"converged (and held) at {at} s"
    assert tr.overshoot(settle_s=None) <= 0.15
    assert not any(tr.hover)


def test_holds_still_behind_a_still_master() -> None:
    spec = paper_spec("default").model_copy(update={"distance_m": 1.5})
    (s,) = run(
        [spec],
        [((0.0, 1.5, 1.0), -math.pi / 2)],
        still(),
        14.0,
        laws=[PredictiveLaw()],
        noise_m=0.0005,
        jitter_ms=0.5,
    )
    tr = s.trace
    d = [x for t, x in zip(tr.t, tr.distance, strict=True) if t >= 6.0]
    th = [abs(x) for t, x in zip(tr.t, tr.theta, strict=True) if t >= 6.0]
    assert float(np.percentile(d, 95)) <= 0.03
    assert math.degrees(float(np.percentile(th, 95))) <= 1.0


def test_follows_a_master_at_half_a_metre_a_second() -> None:
    (s,) = run(
        [paper_spec("default")],
        [((0.0, 2.0, 1.0), -math.pi / 2)],
        line((0.5, 0.0, 0.0), after_s=1.0),
        12.0,
        laws=[PredictiveLaw()],
        noise_m=0.0005,
        jitter_ms=0.5,
    )
    assert s.trace.mean_distance_after(6.0) <= 0.05


def test_commands_are_bounded_and_point_the_right_way() -> None:
    law = PredictiveLaw()
    for t_body, theta in [([5.0, 0, 0], 0.0), ([0, -5.0, 0], 0.0), ([0, 0, 3.0], 0.0)]:
        law.reset()
        u, converged = law.step(error_at(t_body, theta), ZERO, ZERO, 0.0)
        assert not converged
        assert np.all(np.abs(u) <= 1.0) and np.all(np.isfinite(u))
        axis = int(np.argmax(np.abs(t_body)))
        assert math.copysign(1, u[axis]) == math.copysign(1, t_body[axis])


def test_the_tilt_box_binds_far_from_the_goal() -> None:
    # 5 m off diagonally: the unconstrained plan asks for more than the tilt; the
    # box (per body axis) cuts it, and the plan uses the whole of it on both axes.
    law = PredictiveLaw()
    u, _ = law.step(error_at([5.0, 5.0, 0.0]), ZERO, ZERO, 0.0)
    assert law.iterations_used > 0
    assert u[0] == pytest.approx(1.0, abs=0.05) and u[1] == pytest.approx(1.0, abs=0.05)


def test_a_turning_master_moves_the_goal_round_it() -> None:
    # A master turning CCW at 1 rad/s with the goal 1.5 m to its left (+y): the
    # goal moves at ω × r = -1.5 m/s along x; the law asks to go -x.
    law = PredictiveLaw()
    u, _ = law.step(error_at([0, 0, 0]), ZERO, (-1.5, 0.0, 0.0), 0.0, 1.0, ZERO, (0.0, 1.5, 0.0))
    assert u[0] < -0.2
    assert u[3] > 0  # the turn rate fed forward


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_input_raises(bad: float) -> None:
    law = PredictiveLaw()
    with pytest.raises(GeometryError):
        law.step(error_at([0.2, 0.0, 0.0]), ZERO, ZERO, 0.0, goal_offset_world=(bad, 0, 0))
    with pytest.raises(GeometryError):
        law.step(error_at([0.2, 0.0, 0.0]), (bad, 0, 0), ZERO, 0.0)


@pytest.mark.parametrize(
    "kw", [{"step_s": 0.0}, {"horizon_steps": 1}, {"q_velocity": math.nan}, {"ki": -1.0}]
)
def test_bad_params(kw: dict) -> None:
    with pytest.raises(GeometryError):
        PredictiveParams(**kw)


def test_a_formation_selects_it() -> None:
    spec = paper_spec("default").model_copy(update={"law": "predictive"})
    assert isinstance(make_law(spec, ControlConfig(), Airframe()), PredictiveLaw)
