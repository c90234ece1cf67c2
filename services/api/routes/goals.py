"""``/api/v1/goals``: where each slave should be now.

The goal segment of every current assignment whose master is tracked, from the
master's latest pose; the stream's frames carry the same. A dry run of a change
(``?dry_run=true``) shows the goals it would give.
"""

from __future__ import annotations

from fastapi import APIRouter

from services.api.deps import Context
from services.api.goals import goals_of, poses_of
from services.api.schemas import GoalOut

router = APIRouter(prefix="/goals", tags=["formations"])


@router.get("", response_model=list[GoalOut])
def current_goals(ctx: Context) -> list[GoalOut]:
    """The goal segment of every assigned slave whose master is tracked."""
    return goals_of(
        ((a.drone, a.spec) for a in ctx.formations.current()), poses_of(ctx.live.state.snapshot())
    )
