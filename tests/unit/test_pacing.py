"""Tests of services.controller.pacing."""

from __future__ import annotations

import itertools

import pytest

from services.controller.pacing import Pacer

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
