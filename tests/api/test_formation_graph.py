"""The formation graph's rules, as pure functions, and a property over random changes."""

from __future__ import annotations

from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.api import formation_graph as fg
from services.api.errors import (
    ApiError,
    ChainTooDeepError,
    CycleError,
    ProblemsError,
    SlotTakenError,
)
from shared.models import FormationSpec, Side

RULES = fg.Rules(
    drones=("d1", "d2", "d3", "d4", "d5"),
    bodies=("pointer",),
    min_separation_m=0.5,
    max_chain_depth=3,
)


def spec(master: str, side: Side = "left", distance: float = 1.0) -> FormationSpec:
    return FormationSpec(master=master, shape="rectangle", distance_m=distance, side=side)


def test_cycle_through_starts_at_the_drone() -> None:
    graph = {"d1": spec("d3"), "d2": spec("d1"), "d3": spec("d2"), "d4": spec("d1")}
    assert fg.cycle_through(graph, "d1") == ["d1", "d3", "d2"]
    assert fg.cycle_through(graph, "d4") is None  # hangs off the cycle, is not on it
    assert fg.path_to_root(graph, "d4") is None


def test_chains_roots_and_offsets() -> None:
    graph = {
        "d1": spec("pointer", "left", 1.0),
        "d2": spec("d1", "left", 1.0),
        "d3": spec("d1", "right", 2.0),
        "d5": spec("d4", "left", 1.0),
    }
    assert fg.roots(graph) == ["d4", "pointer"]
    assert fg.chains(graph) == [["d4", "d5"], ["pointer", "d1", "d2"], ["pointer", "d1", "d3"]]
    offsets = fg.predicted_offsets(graph)
    assert offsets["d2"] == ("pointer", (0.0, 2.0, 0.0))
    assert offsets["d3"] == ("pointer", (0.0, -1.0, 0.0))
    assert offsets["d5"] == ("d4", (0.0, 1.0, 0.0))
    assert fg.longest_chain_below(graph, "pointer") == ["pointer", "d1", "d2"]


def test_several_problems_of_one_kind_come_together() -> None:
    current = {"d1": spec("pointer"), "d2": spec("d1")}
    changes = [
        fg.Change("d3", spec("d1"), ("body", 0, "drone"), ("body", 0, "spec")),
        fg.Change("d4", spec("pointer"), ("body", 1, "drone"), ("body", 1, "spec")),
    ]
    with pytest.raises(ProblemsError) as info:
        fg.plan(current, changes, RULES)
    assert [type(p) for p in info.value.problems] == [SlotTakenError, SlotTakenError]
    assert [p.loc for p in info.value.problems] == [
        ("body", 0, "spec", "side"),
        ("body", 1, "spec", "side"),
    ]


def test_an_unrelated_stored_problem_does_not_block_a_change() -> None:
    # a graph stored under an older, looser fleet file: d1 -> d2 -> d3 -> d4 -> pointer
    current = {"d4": spec("pointer"), "d3": spec("d4"), "d2": spec("d3"), "d1": spec("d2")}
    plan = fg.plan(current, [fg.Change("d5", spec("pointer", "right"))], RULES)
    assert plan.effective == {"d5": spec("pointer", "right")}


def test_an_unchanged_spec_is_no_change() -> None:
    current = {"d1": spec("pointer")}
    plan = fg.plan(current, [fg.Change("d1", spec("pointer"))], RULES)
    assert plan.effective == {} and plan.requested == ("d1",)


@st.composite
def change_lists(draw: st.DrawFn) -> list[fg.Change]:
    bodies = [*RULES.drones, "pointer"]
    out = []
    for i in range(draw(st.integers(1, 4))):
        drone = draw(st.sampled_from(RULES.drones))
        if draw(st.integers(0, 5)) == 0:
            new = None
        else:
            new = spec(draw(st.sampled_from(bodies)), draw(st.sampled_from(["left", "right"])))
        out.append(fg.Change(drone, new, ("body", i, "drone"), ("body", i, "spec")))
    return out


@settings(max_examples=300, deadline=None)
@given(st.lists(change_lists(), min_size=1, max_size=12))
def test_whatever_is_accepted_is_a_forest_within_the_rules(batches: list[list[fg.Change]]) -> None:
    graph: dict[str, FormationSpec] = {}
    for changes in batches:
        try:
            plan = fg.plan(graph, changes, RULES)
        except ApiError as err:
            assert all(p.message and p.loc for p in err.problems)
            if any(isinstance(p, CycleError | ChainTooDeepError) for p in err.problems):
                assert any(c.spec is not None for c in changes)
            continue
        graph = plan.after
        for drone in graph:
            assert fg.cycle_through(graph, drone) is None
            path = fg.path_to_root(graph, drone)
            assert path is not None and len(path) - 1 <= RULES.max_chain_depth
        slots = Counter((s.master, s.side) for s in graph.values())
        assert max(slots.values(), default=0) <= 1
        assert {d for chain in fg.chains(graph) for d in chain[1:]} == set(graph)
