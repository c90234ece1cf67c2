"""The gate, with injected times: non-finite, jumps, missing and stale bodies."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.mocap.gate import Gate, GateConfig

MS = 1_000_000
Q = (0.0, 0.0, 0.0, 1.0)
PERIOD = 8 * MS  # ~120 Hz


def gate(**kw: object) -> Gate:
    return Gate(GateConfig(**kw))  # type: ignore[arg-type]  # GateConfig's own fields


def test_first_reading_is_trusted_and_quaternion_normalised() -> None:
    g = gate()
    v = g.observe("d1", (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 2.0), 0)
    assert v is not None and v.tracked and v.quality == "ok"
    np.testing.assert_allclose(v.quaternion, Q)


@pytest.mark.parametrize(
    ("position", "quaternion"),
    [
        ((math.nan, 0.0, 0.0), Q),
        ((0.0, math.inf, 0.0), Q),
        ((0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0)),
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)),
    ],
)
def test_non_finite_readings_are_dropped(position, quaternion) -> None:
    g = gate()
    assert g.observe("d1", position, quaternion, 0) is None  # nothing trusted to report yet
    g.observe("d1", (1.0, 1.0, 1.0), Q, PERIOD)
    v = g.observe("d1", position, quaternion, 2 * PERIOD)
    assert v is not None and not v.tracked and v.quality == "stale"
    np.testing.assert_allclose(v.position, (1.0, 1.0, 1.0))  # the last trusted pose
    assert g.nonfinite == 2


def test_motion_within_reach_is_trusted() -> None:
    g = gate(max_speed_mps=5.0, jump_margin_m=0.05)
    g.observe("d1", (0.0, 0.0, 0.0), Q, 0)
    # 5 m/s * 8 ms + 5 cm = 9 cm of reach.
    v = g.observe("d1", (0.089, 0.0, 0.0), Q, PERIOD)
    assert v is not None and v.tracked and g.jumps == 0


def test_a_jump_is_gated_and_carries_the_last_trusted_pose() -> None:
    g = gate(max_speed_mps=5.0, jump_margin_m=0.05)
    g.observe("d1", (0.0, 0.0, 0.0), Q, 0)
    v = g.observe("d1", (0.2, 0.0, 0.0), Q, PERIOD)
    assert v is not None and not v.tracked and v.quality == "jump"
    np.testing.assert_allclose(v.position, (0.0, 0.0, 0.0))
    assert v.measured_ns == 0
    assert g.jumps == 1 and g.quality("d1") == "jump"


def test_a_one_frame_glitch_is_gated_and_the_body_trusted_when_back() -> None:
    g = gate()
    g.observe("d1", (0.0, 0.0, 0.0), Q, 0)
    assert not g.observe("d1", (3.0, 0.0, 0.0), Q, PERIOD).tracked
    v = g.observe("d1", (0.01, 0.0, 0.0), Q, 2 * PERIOD)
    assert v is not None and v.tracked and v.quality == "ok"


def test_a_body_that_really_moved_is_trusted_after_settle_frames() -> None:
    g = gate(settle_frames=3)
    g.observe("d1", (0.0, 0.0, 0.0), Q, 0)
    verdicts = [g.observe("d1", (3.0, 0.0, 0.0), Q, k * PERIOD) for k in (1, 2, 3)]
    assert [v.quality for v in verdicts] == ["jump", "jump", "ok"]
    np.testing.assert_allclose(verdicts[-1].position, (3.0, 0.0, 0.0))


def test_inconsistent_outliers_never_settle() -> None:
    g = gate(settle_frames=3)
    g.observe("d1", (0.0, 0.0, 0.0), Q, 0)
    for k in range(1, 10):
        v = g.observe("d1", (3.0 * (-1) ** k, 0.0, 0.0), Q, k * PERIOD)
        assert v is not None and not v.tracked


def test_reach_grows_with_time_since_the_last_trusted_reading() -> None:
    g = gate(max_speed_mps=5.0, jump_margin_m=0.05)
    g.observe("d1", (0.0, 0.0, 0.0), Q, 0)
    # Gone for 0.5 s (missing from frames), back 2 m away: 5 * 0.5 + 0.05 >= 2.
    assert g.observe("d1", None, None, 100 * MS).quality == "stale"
    v = g.observe("d1", (2.0, 0.0, 0.0), Q, 500 * MS)
    assert v is not None and v.tracked


def test_missing_from_a_frame_is_stale_at_once() -> None:
    g = gate()
    assert g.observe("d1", None, None, 0) is None
    g.observe("d1", (1.0, 0.0, 0.0), Q, PERIOD)
    v = g.observe("d1", None, None, 2 * PERIOD)
    assert v is not None and not v.tracked and v.quality == "stale"
    v = g.observe("d1", (1.0, 0.0, 0.0), Q, 3 * PERIOD)
    assert v is not None and v.tracked


def test_expire_reports_bodies_no_frame_mentioned_for_stale_after() -> None:
    g = gate(stale_after_ns=200 * MS)
    g.observe("d1", (1.0, 0.0, 0.0), Q, 0)
    g.observe("d2", (2.0, 0.0, 0.0), Q, 100 * MS)
    assert g.expire(200 * MS) == []
    stale = g.expire(250 * MS)
    assert [v.body for v in stale] == ["d1"]
    assert not stale[0].tracked and stale[0].quality == "stale"
    assert {v.body for v in g.expire(301 * MS)} == {"d1", "d2"}
    assert g.quality("d1") == "stale"
