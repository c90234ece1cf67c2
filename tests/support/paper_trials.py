"""The paper's two trials as one simulated world, for the closed-loop test and benchmark.

Four simulated drones and two still masters. Around the pointer (heading 135°,
into the second quadrant) two slaves start as in Fig. 4, the master come
closer: |T| = 1.0 m, inside their goals; around a second marker (heading -45°,
the fourth quadrant) two start as in Fig. 5, the master gone away: |T| = 1.5 m,
beyond their goals. Lp = Lq = 0.5 m, L = 2.0 m, Δ = 0.1 m, δ = 3°; each slave
0.1 m below its goal's height and 10° off in yaw (as ``bench.offline.paper_start``).
Each trial has one slave on the left flown by one law and one on the right
flown by the other, so that each law flies both trials and both sides.
"""

from __future__ import annotations

import math

from shared.models import FormationSpec, Law, Side
from tests.support.world import BodyAt, DroneAt, beside

L, SPAN, DZ = 2.0, 0.5, 0.1
#: Each trial's master and the paper's initial |T|, m.
MASTERS = {
    "approach": BodyAt("pointer", (0.0, 0.0, 1.0 + DZ), 135.0, SPAN),
    "away": BodyAt("marker", (8.0, 0.0, 1.0 + DZ), -45.0, SPAN),
}
INITIAL_T_M = {"approach": 1.0, "away": 1.5}
#: (slave, trial, side, law).
SLAVES: list[tuple[str, str, Side, Law]] = [
    ("d1", "approach", "left", "paper"),
    ("d2", "approach", "right", "default"),
    ("d3", "away", "left", "default"),
    ("d4", "away", "right", "paper"),
]


def drone(ident: str, trial: str, side: str) -> DroneAt:
    """Where a trial's slave stands: on its goal's normal, |T| from the goal, 10° off in yaw."""
    body = MASTERS[trial]
    horizontal = math.sqrt(INITIAL_T_M[trial] ** 2 - DZ**2)
    sign = -1.0 if trial == "approach" else 1.0  # inside its goal, or beyond it
    at = beside(body.at, body.yaw_deg, side, L + sign * horizontal)
    yaw = body.yaw_deg - 90.0 + (10.0 if trial == "approach" else -10.0)
    return DroneAt(ident, at, yaw, SPAN)


def spec(trial: str, side: Side, law: Law) -> FormationSpec:
    """The paper's rectangle behind the trial's master."""
    return FormationSpec(
        master=MASTERS[trial].id,
        shape="rectangle",
        distance_m=L,
        master_span_m=SPAN,
        side=side,
        law=law,
    )


def world_layout() -> tuple[list[DroneAt], list[BodyAt]]:
    """The drones and bodies of the world."""
    drones = [drone(ident, trial, side) for ident, trial, side, _ in SLAVES]
    return drones, [MASTERS["approach"], MASTERS["away"]]
