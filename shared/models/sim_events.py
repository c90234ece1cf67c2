"""What the simulator reports happening, and live occlusions (keys ``wingman/sim/events``,
``wingman/sim/occlude``). Simulator only: a lab has neither.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from shared.models.base import BodyId, Message, StampNs

#: ``pcmd_move`` / ``pcmd_hover``: a simulated drone's firmware executed an
#: ``AT*PCMD`` whose progressive flag (bit 0) differs from the one before (the
#: first PCMD of a run counts as a change). ``occluded`` / ``visible``: the
#: NatNet server built the first frame with the body lost / seen again.
SimEventKind = Literal["pcmd_move", "pcmd_hover", "occluded", "visible"]
#: How a body is lost: flagged untracked in frames, or missing from them.
OcclusionMode = Literal["untracked", "missing"]


class SimEvent(Message):
    """One transition inside the simulator, stamped where it happened."""

    v: Literal[1] = 1
    stamp_ns: StampNs = Field(
        description="when it happened, time.time_ns() in the simulator process (one clock for "
        "every event, so differences between events are the simulator's own)"
    )
    body: BodyId = Field(description="the drone (pcmd_*) or the body (occluded, visible)")
    kind: SimEventKind
    sim_time_s: float = Field(
        description="pcmd_*: the arena's simulated time, s; occluded/visible: the NatNet "
        "server's time since it started, s"
    )


class SimOcclude(Message):
    """Lose a body from the simulated mocap now, for a while (``wingman sim --live``)."""

    v: Literal[1] = 1
    body: BodyId = Field(description="the body id (or its rigid-body name)")
    duration_s: float = Field(gt=0, description="how long the cameras lose it, s")
    mode: OcclusionMode = Field(
        default="untracked",
        description="'untracked' keeps it in frames with the tracking-valid flag cleared (as "
        "Motive does); 'missing' leaves it out of frames",
    )
