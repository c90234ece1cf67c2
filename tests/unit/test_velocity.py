"""Tests of shared.laws.velocity: least-squares velocity from timestamped poses."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from shared.errors import GeometryError
from shared.laws.velocity import VelocityEstimator, VelocityParams

MS = 1_000_000


def feed(
    est: VelocityEstimator,
    v: tuple[float, float, float],
    n: int,
    rate_hz: float = 100.0,
    jitter_ms: float = 0.0,
    noise_m: float = 0.0,
    seed: int = 0,
    t0_ns: int = 10**9,
) -> None:
    rng = random.Random(seed)
    for i in range(n):
        t = i / rate_hz
        stamp = (
            t0_ns + round(t * 1e9 + rng.gauss(0.0, jitter_ms * MS))
            if jitter_ms
            else t0_ns + round(t * 1e9)
        )
        pos = [vi * t + (rng.gauss(0.0, noise_m) if noise_m else 0.0) for vi in v]
        est.update(stamp, pos, frame_seq=i)


def test_zero_until_enough_samples() -> None:
    est = VelocityEstimator()
    assert not est.ready
    assert est.velocity().tolist() == [0.0, 0.0, 0.0]
    feed(est, (1.0, 0.0, 0.0), 2)
    assert not est.ready and est.velocity().tolist() == [0.0, 0.0, 0.0]
    feed(est, (1.0, 0.0, 0.0), 3)
    assert est.ready


def test_constant_velocity_is_exact() -> None:
    est = VelocityEstimator()
    feed(est, (0.5, -0.25, 0.1), 50)
    assert est.velocity() == pytest.approx([0.5, -0.25, 0.1], abs=1e-9)


def test_robust_to_stamp_jitter_and_noise() -> None:
    errs = []
    for seed in range(20):
        est = VelocityEstimator()
        feed(est, (0.5, 0.0, 0.0), 60, jitter_ms=1.0, noise_m=0.0005, seed=seed)
        errs.append(abs(est.velocity()[0] - 0.5))
    # Two-point differences would be off by ~0.5 m/s · 1.4 ms / 10 ms = 0.07 m/s.
    assert max(errs) < 0.04
    assert sum(errs) / len(errs) < 0.015


def test_repeated_frames_are_ignored() -> None:
    est = VelocityEstimator()
    for i in range(20):
        t = i * 10 * MS
        est.update(t + 10**9, (0.01 * i, 0.0, 0.0), frame_seq=i)
        est.update(t + 10**9 + MS, (0.01 * i, 0.0, 0.0), frame_seq=i)  # the same frame again
        est.update(t + 10**9, (5.0, 0.0, 0.0))  # same stamp: ignored
    assert est.velocity()[0] == pytest.approx(1.0, abs=1e-6)
    assert est.ignored == 40


def test_frozen_value_is_taken_only_once_still_for_half_a_window() -> None:
    est = VelocityEstimator()
    feed(est, (1.0, 0.0, 0.0), 20)  # moving, last at t = 0.19 s, x = 0.19
    last = 10**9 + 190 * MS
    # The mocap repeats the last value for 30 ms: not evidence of a stop.
    for k in (10, 20, 30):
        est.update(last + k * MS, (0.19, 0.0, 0.0))
    assert est.velocity()[0] == pytest.approx(1.0, abs=1e-6)
    # Still for longer: it is a stop.
    for k in range(60, 400, 10):
        est.update(last + k * MS, (0.19, 0.0, 0.0))
    assert est.velocity()[0] == pytest.approx(0.0, abs=1e-6)


def test_gap_and_teleport_restart_the_history() -> None:
    est = VelocityEstimator()
    feed(est, (1.0, 0.0, 0.0), 20)
    # A 2 m jump in 10 ms (200 m/s): a teleport, not a velocity.
    est.update(10**9 + 200 * MS, (2.19, 0.0, 0.0))
    assert est.restarts == 1
    assert not est.ready
    assert est.velocity().tolist() == [0.0, 0.0, 0.0]
    # A long silence.
    est2 = VelocityEstimator()
    feed(est2, (1.0, 0.0, 0.0), 20)
    est2.update(10**9 + 2000 * MS, (2.0, 0.0, 0.0))
    assert est2.restarts == 1 and not est2.ready


def test_non_finite_input_is_ignored() -> None:
    est = VelocityEstimator()
    feed(est, (1.0, 0.0, 0.0), 10)
    est.update(10**9 + 100 * MS, (math.nan, 0.0, 0.0))
    est.update(10**9 + 110 * MS, (math.inf, 0.0, 0.0))
    est.update(10**9 + 120 * MS, "xyz")
    assert est.ignored == 3
    assert np.all(np.isfinite(est.velocity()))


def test_lag_is_half_the_window_under_constant_acceleration() -> None:
    est = VelocityEstimator(VelocityParams(window_s=0.1))
    a = 2.0
    for i in range(100):
        t = i / 100
        est.update(10**9 + round(t * 1e9), (0.5 * a * t * t, 0.0, 0.0), frame_seq=i)
    t_last = 0.99
    assert est.velocity()[0] == pytest.approx(a * (t_last - est.params.lag_s), abs=0.01)


@pytest.mark.parametrize(
    "kw", [{"window_s": 0.0}, {"window_s": math.nan}, {"max_gap_s": -1.0}, {"min_samples": 1}]
)
def test_bad_params(kw: dict) -> None:
    with pytest.raises(GeometryError):
        VelocityParams(**kw)
