"""The paper's two trials, flown by both laws through every real process.

The world is ``tests/support/paper_trials.py``: the Fig. 4 start (|T| = 1.0 m,
the master come closer) and the Fig. 5 start (|T| = 1.5 m, the master gone
away), each flown by the paper's law on one side and the default law on the
other, behind masters heading into the second and fourth quadrants.

Judged on the simulator's truth: the default law must settle into Δ/δ and
hold it; the paper's law (Eq. 8, latched: it hovers at Δ/δ and re-engages only
past 1.5 Δ or 1.5 δ) must reach Δ/δ and stay within its latch band. The final
quadrilateral O, p, q2, q1 must be the rectangle, on its side.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.paper_trials import INITIAL_T_M, MASTERS, SLAVES, spec, world_layout
from tests.support.shapes import shape_problems
from tests.support.world import World

pytestmark = pytest.mark.integration


def test_both_trials_converge_for_both_laws(tmp_path: Path, zenoh_router: str) -> None:
    drones, bodies = world_layout()
    with World(tmp_path, zenoh_router, drones, bodies) as w:
        w.take_off()
        for ident, trial, side, law in SLAVES:
            w.assign(ident, spec(trial, side, law))
        default = [i for i, *_, law in SLAVES if law == "default"]
        paper = [i for i, *_, law in SLAVES if law == "paper"]
        w.wait_converged(default, timeout=30, hold_s=2.0)
        w.wait(
            lambda: all(any(w.in_band(d, s) for s in w.samples(d)) for d in paper),
            45,
            "the paper law's slaves within Δ/δ",
        )
        w.wait_converged(paper, timeout=45, hold_s=2.0, slack=1.5)

        for ident, trial, side, law in SLAVES:
            m = w.metrics(ident)
            # The start is the paper's |T| (take-off leaves the height a few cm off).
            assert m.initial_distance_m == pytest.approx(INITIAL_T_M[trial], abs=0.1), (ident, m)
            master = MASTERS[trial].id
            # Within Δ (default) or the latch's 1.5 Δ (paper), plus the yaw error's share.
            tol = 0.13 if law == "default" else 0.18
            problems = shape_problems(w.segment(master), w.segment(ident), w.spec(ident), tol)
            assert not problems, (ident, trial, side, law, problems)
            if law == "default":
                assert m.translation_converge_s is not None and m.translation_converge_s < 8.0, m
                # Converged, it keeps controlling (moves) inside the band: it never
                # hovers on the wire, where the hover's drift would walk it out again.
                # The law's own hover would last (until the drift walks it out). A hover
                # that a move ends within 0.1 s is a late command gone stale at the gateway
                # on a loaded host, or a failsafe's (the controller's, not the law's).
                flips = w.sim_events(ident, since_ns=w.assigned_at(ident))
                hovers = [
                    e
                    for e, after in zip(flips, [*flips[1:], None], strict=True)
                    if e.kind == "pcmd_hover"
                    and not (after is not None and after.sim_time_s - e.sim_time_s <= 0.1)
                ]
                assert not hovers, [(e.kind, round(e.sim_time_s, 2)) for e in flips]
