"""The chain pointer -> d1 -> d2 -> d3 through every real process: shapes, sides, reassignment.

The demo's chain (a rectangle, a square, a trapezoid, one per link), all on
one side of a still pointer: on the left of a pointer heading into the first
quadrant, and mirrored on the right of one heading into the third. Judged on
the simulator's truth: every slave settles into Δ/δ of its own master and the
quadrilateral of each link is its shape, on its side. Then d3's master is
changed at runtime, from d2 to the pointer: d3 flies to its new place, the
others stay put, and d3 no longer holds when d2 does.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from shared.models import FormationSpec, Side
from tests.support.shapes import shape_problems
from tests.support.world import BodyAt, DroneAt, World, beside

pytestmark = pytest.mark.integration

#: Each link: the slave, its span (m), its formation, and where it starts: its
#: distance from the pointer's line (m, on the chain's side), its offset along the
#: pointer's heading (m) and its yaw offset from its place (deg).
LINKS: list[tuple[str, float, dict[str, object], tuple[float, float, float]]] = [
    (
        "d1",
        1.0,
        {"master": "pointer", "shape": "rectangle", "distance_m": 2.0, "master_span_m": 1.0},
        (1.3, 0.4, 15.0),
    ),
    ("d2", 1.0, {"master": "d1", "shape": "square", "master_span_m": 1.0}, (2.4, -0.4, -10.0)),
    (
        "d3",
        0.6,
        {
            "master": "d2",
            "shape": "trapezoid",
            "distance_m": 1.5,
            "master_span_m": 1.0,
            "slave_span_m": 0.6,
        },
        (3.8, 0.3, 20.0),
    ),
]
#: d3's new place: the pointer's trapezoid, farther out than d2.
REASSIGNED: dict[str, object] = {
    "master": "pointer",
    "shape": "trapezoid",
    "distance_m": 5.5,
    "master_span_m": 1.0,
    "slave_span_m": 0.6,
}


@pytest.mark.parametrize(
    ("heading_deg", "side"), [(30.0, "left"), (-150.0, "right")], ids=["q1-left", "q3-right"]
)
def test_chain_converges_in_shape_and_a_master_can_be_reassigned(
    tmp_path: Path, zenoh_router: str, heading_deg: float, side: Side
) -> None:
    pointer = BodyAt("pointer", (0.0, 0.0, 1.0), heading_deg, 1.0)
    drones = [
        DroneAt(
            ident, beside(pointer.at, heading_deg, side, n, along), heading_deg - 90 + yaw, span
        )
        for ident, span, _, (n, along, yaw) in LINKS
    ]
    specs = {ident: FormationSpec.model_validate({"side": side, **kw}) for ident, _, kw, _ in LINKS}
    with World(tmp_path, zenoh_router, drones, [pointer]) as w:
        w.take_off()
        for ident, spec in specs.items():
            w.assign(ident, spec)
        w.wait_converged(specs, timeout=40, hold_s=2.0)
        for ident, spec in specs.items():
            problems = shape_problems(w.segment(spec.master), w.segment(ident), spec)
            assert not problems, (ident, spec.shape, side, problems)
            assert w.status(ident).state == "tracking"

        # d3 follows the pointer from now on, farther out.
        before = {d: w.body(d).position for d in ("d1", "d2")}
        new = FormationSpec.model_validate({"side": side, **REASSIGNED})
        w.assign("d3", new)
        assert w.error("d3").distance_m > 0.8  # about a metre from its new place
        w.wait_converged(["d3"], timeout=30, hold_s=2.0)
        assert not shape_problems(w.segment("pointer"), w.segment("d3"), new)
        assert w.held("d1", 2.0) and w.held("d2", 2.0)
        for d in ("d1", "d2"):
            moved = [abs(a - b) for a, b in zip(w.body(d).position, before[d], strict=True)]
            assert max(moved) < 0.15, (d, moved)

        # d2 lost from the mocap: d2 hovers, d3 (no longer its slave) keeps tracking.
        since = time.time_ns()
        w.occlude("d2", 1.0)
        w.wait(lambda: w.sim_events("d2", "visible", since), 10, "d2 visible again")
        assert "failsafe_hover" in {s.state for s in w.statuses_of("d2", since)}
        assert {s.state for s in w.statuses_of("d3", since)} == {"tracking"}
        assert w.held("d3", 1.0)
