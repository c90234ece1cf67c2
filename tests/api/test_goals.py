"""Where each slave should be: ``/api/v1/goals``, a dry run's goals, the stream's."""

from __future__ import annotations

import pytest

from tests.support.api import Harness, pose

#: the pointer's segment O -> p along world +x, 0.5 m long, 1 m up
POINTER = pose("pointer", 7).model_copy(
    update={"position": (0.25, 0.0, 1.0), "segment": ((0.0, 0.0, 1.0), (0.5, 0.0, 1.0))}
)
SQUARE = {"master": "pointer", "shape": "square", "master_span_m": 0.5}
#: a square on the left of +x: L = Lp = Lq = 0.5 m, so the goal is 0.5 m along +y
LEFT_GOAL = [[0.0, 0.5, 1.0], [0.5, 0.5, 1.0]]


def flat(segment: list[list[float]]) -> list[float]:
    return [v for point in segment for v in point]


def test_each_assigned_slave_has_its_goal_from_its_masters_pose(api: Harness) -> None:
    api.client.put("/api/v1/formations/d1", json=SQUARE)
    assert api.client.get("/api/v1/goals").json() == []  # the pointer is not seen yet
    api.live.state.on_pose(POINTER)
    [goal] = api.client.get("/api/v1/goals").json()
    assert (goal["drone"], goal["master"], goal["master_frame_seq"]) == ("d1", "pointer", 7)
    assert flat(goal["segment"]) == pytest.approx(flat(LEFT_GOAL))
    # an untracked master gives no goal
    api.live.state.on_pose(POINTER.model_copy(update={"tracked": False, "frame_seq": 8}))
    assert api.client.get("/api/v1/goals").json() == []


def test_a_dry_run_shows_the_goals_it_would_give(api: Harness) -> None:
    api.live.state.on_pose(POINTER)
    r = api.client.put("/api/v1/formations/d1?dry_run=true", json={**SQUARE, "side": "right"})
    assert r.status_code == 200
    [goal] = r.json()["goals"]
    assert flat(goal["segment"]) == pytest.approx([0.0, -0.5, 1.0, 0.5, -0.5, 1.0])
    assert api.client.get("/api/v1/goals").json() == []  # nothing was changed


def test_the_stream_carries_the_goals_and_command_rates(api: Harness) -> None:
    api.client.put("/api/v1/formations/d1", json=SQUARE)
    api.live.state.on_pose(POINTER)
    with api.client.websocket_connect("/api/v1/stream") as ws:
        frame = ws.receive_json()
    [goal] = frame["goals"]
    assert goal["drone"] == "d1" and flat(goal["segment"]) == pytest.approx(flat(LEFT_GOAL))
    assert frame["commands_per_s"] == {}
