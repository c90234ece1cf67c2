"""Tests of services.controller.pacing."""

from __future__ import annotations

import itertools

import pytest

from services.controller.pacing import CommandRate, Pacer

MS = 1_000_000


def test_paces_100_hz_frames_to_30_per_second() -> None:
    pacer = Pacer(30.0)
    sent = [t for t in range(0, 10_000 * MS, 10 * MS) if pacer.ready(t)]
    assert len(sent) == 300
    gaps = {b - a for a, b in itertools.pairwise(sent)}
    assert gaps <= {30 * MS, 40 * MS}


def test_never_faster_than_the_rate_on_average_with_bursts() -> None:
    pacer = Pacer(30.0)
    sent = [t for t in range(0, 1000 * MS, MS) if pacer.ready(t)]
    assert len(sent) <= 31


def test_restarts_after_a_pause_without_bursting() -> None:
    pacer = Pacer(10.0)
    assert pacer.ready(0)
    assert not pacer.ready(50 * MS)
    assert pacer.ready(5000 * MS)
    assert not pacer.ready(5010 * MS)
    assert pacer.ready(5100 * MS)


def test_bad_rate() -> None:
    with pytest.raises(ValueError):
        Pacer(0.0)


def test_lagging_at_the_threshold_does_not_flap() -> None:
    """A controller at ~28.3 commands/s (a loaded host) counted 28.0 and 28.5 in turn and
    logged "behind the control rate" and "back at the control rate" ten times a second."""
    rate = CommandRate(30.0)
    seen: list[tuple[float | None, bool]] = []
    period_ns = round(1e9 / 28.3)
    t = 0
    for tick in range(1, 101):  # 10 s, looked at every 0.1 s as the controller does
        while t <= tick * 100 * MS:
            rate.note(t)
            t += period_ns
        if tick > 30:  # past the first whole window
            seen.append((rate.rate(tick * 100 * MS), rate.lagging(tick * 100 * MS)))
    assert {r for r, _ in seen} == {28.0, 28.5}  # the count straddles the threshold
    assert seen[-1][1] and sum(a[1] != b[1] for a, b in itertools.pairwise(seen)) <= 1, seen
    for tick in range(101, 141):  # back at 30 Hz: no longer lagging once the window is
        while t <= tick * 100 * MS:
            rate.note(t)
            t += round(1e9 / 30)
    assert rate.rate(140 * 100 * MS) == 30.0 and not rate.lagging(140 * 100 * MS)
