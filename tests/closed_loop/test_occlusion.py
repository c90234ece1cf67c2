"""Losing a drone from the mocap, through every real process: it hovers at once, then resumes.

A chain pointer -> d1 -> d2 -> d3 behind a pointer circling at 0.25 m/s, so
that every slave flies move commands all along (a moving master is tracked,
never hovered on). The simulator loses a body from its NatNet frames
(``SimOcclude``) and reports, on its own clock, the first frame without it and
the first hover PCMD (flag 0) each firmware executes after that: the hover
must be on the wire within 200 ms.

* Losing the leaf d3: d3 hovers, its masters fly on; d3 resumes when seen again.
* Losing d1, the master of the sub-chain: d1 hovers (its own pose), d2 hovers
  (its master's pose), d3 holds (its master holds); all resume afterwards.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from shared.models import FormationSpec
from shared.models.sim_events import SimEvent, SimEventKind
from tests.support.world import BodyAt, DroneAt, World

pytestmark = pytest.mark.integration

NS = 1_000_000_000
#: The reaction the controller owes: its own pose lost -> hover on the wire, s.
HOVER_WITHIN_S = 0.2
#: A slave whose master holds hovers one status hop later, s.
HOLD_WITHIN_S = 0.5
OCCLUSION_S = 1.5
CHAIN = ["d1", "d2", "d3"]


def first(w: World, body: str, kind: SimEventKind, since_ns: int, what: str) -> SimEvent:
    return w.wait(lambda: w.sim_events(body, kind, since_ns), 10, what)[0]


def speed_before(w: World, drone: str, stamp_ns: int) -> float:
    """The drone's true horizontal speed at its last truth sample before ``stamp_ns``, m/s."""
    sample = [s for s in w.samples(drone) if s.stamp_ns < stamp_ns][-1]
    return math.hypot(*sample.truth.velocity[:2])


def occlude(w: World, body: str) -> tuple[SimEvent, SimEvent]:
    """Lose ``body`` for OCCLUSION_S; the simulator's occluded and visible events."""
    asked = w.occlude(body, OCCLUSION_S)
    lost = first(w, body, "occluded", asked, f"{body} occluded")
    back = first(w, body, "visible", lost.stamp_ns, f"{body} visible again")
    return lost, back


def test_an_occluded_drone_hovers_within_200_ms_and_its_sub_chain_holds(
    tmp_path: Path, zenoh_router: str
) -> None:
    pointer = BodyAt("pointer", (0.0, 0.0, 1.0), 0.0, 0.5)
    drones = [
        DroneAt("d1", (0.3, 1.5), -80.0),
        DroneAt("d2", (0.6, 3.1), -100.0),
        DroneAt("d3", (0.2, 4.6), -85.0),
    ]
    specs = {
        "d1": FormationSpec(master="pointer", shape="rectangle", distance_m=2.0),
        "d2": FormationSpec(master="d1", shape="rectangle", distance_m=1.5),
        "d3": FormationSpec(master="d2", shape="rectangle", distance_m=1.5),
    }
    with World(
        tmp_path, zenoh_router, drones, [pointer], pointer="circle:radius=0.5,speed=0.25"
    ) as w:
        w.take_off()
        for ident, spec in specs.items():
            w.assign(ident, spec)
        w.wait_converged(CHAIN, timeout=40, hold_s=1.5)
        assert not any(w.hovering(d) for d in CHAIN), "a moving master is tracked with moves"

        # The leaf: d3 hovers at once; d1 and d2 fly on.
        lost, back = occlude(w, "d3")
        hover = first(w, "d3", "pcmd_hover", lost.stamp_ns, "d3's hover PCMD")
        print("d3 hover after d3 lost, s:", (hover.stamp_ns - lost.stamp_ns) / NS)
        assert (hover.stamp_ns - lost.stamp_ns) / NS <= HOVER_WITHIN_S, (lost, hover)
        assert hover.stamp_ns < back.stamp_ns
        moves = w.sim_events("d3", "pcmd_move", hover.stamp_ns)
        assert not moves or moves[0].stamp_ns >= back.stamp_ns, "d3 moved while lost"
        for d in ("d1", "d2"):
            hovers = w.sim_events(d, "pcmd_hover", lost.stamp_ns)
            assert not hovers or hovers[0].stamp_ns >= back.stamp_ns, f"{d} hovered for d3"
        assert "failsafe_hover" in {s.state for s in w.statuses_of("d3", lost.stamp_ns)}
        first(w, "d3", "pcmd_move", back.stamp_ns, "d3 moving again")
        w.wait_converged(["d3"], timeout=20, hold_s=1.0)

        # The master of the sub-chain: d1, d2 and d3 all hover; all resume. It is lost while
        # they fly (a converged drone may already be on a hover PCMD, which no loss changes).
        def moving(d: str) -> bool:
            pcmds = [e for e in w.sim_events(d) if e.kind in ("pcmd_move", "pcmd_hover")]
            return bool(pcmds) and pcmds[-1].kind == "pcmd_move"

        w.wait(lambda: all(moving(d) for d in CHAIN), 20, "d1, d2 and d3 flying", interval=0.005)
        lost, back = occlude(w, "d1")
        reaction = {}
        for d in CHAIN:
            hover = first(w, d, "pcmd_hover", lost.stamp_ns, f"{d}'s hover PCMD")
            assert hover.stamp_ns < back.stamp_ns, d
            moves = w.sim_events(d, "pcmd_move", hover.stamp_ns)
            assert not moves or moves[0].stamp_ns >= back.stamp_ns, f"{d} moved while d1 was lost"
            reaction[d] = (hover.stamp_ns - lost.stamp_ns) / NS
        print("hover after d1 lost, s:", reaction)
        assert reaction["d1"] <= HOVER_WITHIN_S and reaction["d2"] <= HOVER_WITHIN_S, reaction
        assert reaction["d3"] <= HOLD_WITHIN_S, reaction
        states = {d: {s.state for s in w.statuses_of(d, lost.stamp_ns)} for d in CHAIN}
        assert "failsafe_hover" in states["d1"] and "failsafe_hover" in states["d2"], states
        assert "holding" in states["d3"], states
        # They held where they were: braked to a stop while the pointer flew on.
        for d in CHAIN:
            held = speed_before(w, d, back.stamp_ns)
            assert held < 0.1, f"{d} at {held:.2f} m/s as d1 came back (the pointer flies 0.25)"
        for d in CHAIN:
            first(w, d, "pcmd_move", back.stamp_ns, f"{d} moving again")
        w.wait_converged(CHAIN, timeout=25, hold_s=1.0)
