"""The formation graph, as pure functions: is a set of assignments safe to fly?

Each slave follows exactly one master, so the assignments form a graph in
which every drone has at most one outgoing edge (slave -> master). A valid
graph is a forest: its roots are bodies that follow nothing (the pointer, or a
drone without an assignment), and every slave hangs off one root by a chain.

:func:`plan` applies a list of changes to the current graph and checks the
result as a whole, raising the first category of problems that it finds, every
problem of that category at once:

1. not found (404): the slave is not a fleet drone; the master is not a fleet
   drone or body;
2. invalid (422): a drone named twice in one batch; a drone that follows
   itself; a goal nearer its master than ``min_separation_m``;
3. conflict (409): a cycle of masters; a chain deeper than
   ``max_chain_depth``; two slaves on the same side of one master.

Conflicts are only reported where a changed drone is involved, so that an
assignment already stored never blocks an unrelated change. What is allowed
but doubtful comes back as warnings (see :func:`warnings_for`).

Geometry of the predicted positions: a slave's goal segment is parallel to its
master's segment, ``distance_m`` (L) to its left or right (left is CCW, as in
Eq. 1 of the paper) and ``altitude_offset_m`` above it. So in the frame of a
chain's root (x along the root's segment, y to its left, z up) each slave's
segment midpoint is its master's plus ``(0, +-L, altitude_offset_m)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

from pydantic import ValidationError

from services.api.errors import (
    ApiError,
    ChainTooDeepError,
    CycleError,
    DuplicateDroneError,
    InvalidSpecError,
    Loc,
    SelfMasterError,
    SlotTakenError,
    TooCloseError,
    UnknownBodyError,
    UnknownDroneError,
    raise_all,
)
from shared.fleet import Fleet
from shared.models import FormationSpec
from shared.models.base import Vec3

Graph = Mapping[str, FormationSpec]


@dataclass(frozen=True)
class Rules:
    """What the fleet file says about formations."""

    drones: tuple[str, ...]
    bodies: tuple[str, ...] = ()
    min_separation_m: float = 0.5
    max_chain_depth: int = 8
    marker_spans_m: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def from_fleet(cls, fleet: Fleet) -> Rules:
        spans = {d.id: d.marker_span_m for d in fleet.drones}
        spans.update({b.id: b.marker_span_m for b in fleet.bodies})
        return cls(
            drones=tuple(d.id for d in fleet.drones),
            bodies=tuple(b.id for b in fleet.bodies),
            min_separation_m=fleet.control.min_separation_m,
            max_chain_depth=fleet.control.max_chain_depth,
            marker_spans_m=spans,
        )

    @property
    def all_bodies(self) -> tuple[str, ...]:
        """Everything a slave may follow: drones first, then the other bodies."""
        return self.drones + self.bodies


@dataclass(frozen=True)
class Change:
    """Set (``spec``) or clear (``None``) one drone's assignment.

    ``drone_loc`` and ``spec_loc`` say where in the request the drone and the
    spec came from, so that every problem can name its place.
    """

    drone: str
    spec: FormationSpec | None
    drone_loc: Loc = ("path", "drone")
    spec_loc: Loc = ("body",)


#: One drone of a request: (drone, its spec as sent or None to clear, where the drone
#: and the spec are in the request).
Requested = tuple[str, Mapping[str, Any] | None, Loc, Loc]


def changes_from(requested: Sequence[Requested], rules: Rules) -> list[Change]:
    """The changes a request asks for, each spec validated with the master span it
    leaves out (Lp) taken from the master's marker_span_m in the fleet file (Lq and L
    then default to it as the shape says, and a broken rule names that Lp); a span
    the request gives is kept. Every problem of every spec at once, at its place."""
    changes: list[Change] = []
    problems: list[ApiError] = []
    for drone, data, drone_loc, spec_loc in requested:
        if data is None:
            changes.append(Change(drone, None, drone_loc, spec_loc))
            continue
        master = data.get("master")
        if "master_span_m" not in data and isinstance(master, str):
            span = rules.marker_spans_m.get(master)
            data = data if span is None else {**data, "master_span_m": span}
        try:
            changes.append(Change(drone, FormationSpec.model_validate(data), drone_loc, spec_loc))
        except ValidationError as err:
            problems += [
                InvalidSpecError((*spec_loc, *e["loc"]), e["msg"], e["type"])
                for e in err.errors(include_url=False)
            ]
    raise_all(problems)
    return changes


@dataclass(frozen=True)
class FormationWarning:
    """Allowed, but worth a second look."""

    loc: Loc
    message: str


@dataclass(frozen=True)
class Plan:
    """The outcome of a valid set of changes."""

    before: dict[str, FormationSpec]
    after: dict[str, FormationSpec]
    #: only the changes that change something: drone -> new spec, or None for a clear
    effective: dict[str, FormationSpec | None]
    warnings: list[FormationWarning]
    #: every drone the request named (and, with ``replace``, every drone it cleared)
    requested: tuple[str, ...] = ()


def goal_distance_m(spec: FormationSpec) -> float:
    """How far a slave's goal segment lies from its master's segment, m."""
    return math.hypot(spec.length_m, spec.altitude_offset_m)


def plan(current: Graph, changes: Sequence[Change], rules: Rules, *, replace: bool = False) -> Plan:
    """Apply ``changes`` to ``current``, check the result, and return the plan.

    With ``replace``, every drone of ``current`` that ``changes`` does not name
    is cleared. Raises an :class:`~services.api.errors.ApiError` (a group when
    there are several problems of one category).
    """
    changes = list(changes)
    if replace:
        named = {c.drone for c in changes}
        changes += [Change(d, None, ("body",), ("body",)) for d in current if d not in named]
    raise_all(_not_found(changes, rules))
    raise_all(_invalid(changes, rules))
    after = dict(current)
    for change in changes:
        if change.spec is None:
            after.pop(change.drone, None)
        else:
            after[change.drone] = change.spec
    sets = [c for c in changes if c.spec is not None and current.get(c.drone) != c.spec]
    raise_all(_conflicts(after, sets, rules))
    effective: dict[str, FormationSpec | None] = {}
    for change in changes:
        if current.get(change.drone) != change.spec:
            effective[change.drone] = change.spec
    return Plan(
        before=dict(current),
        after=after,
        effective=effective,
        warnings=warnings_for(current, after, changes, rules),
        requested=tuple(dict.fromkeys(c.drone for c in changes)),
    )


def _not_found(changes: Sequence[Change], rules: Rules) -> Iterable[ApiError]:
    for change in changes:
        if change.drone not in rules.drones:
            yield UnknownDroneError(change.drone, rules.drones, change.drone_loc)
        if change.spec is not None and change.spec.master not in rules.all_bodies:
            yield UnknownBodyError(
                change.spec.master, rules.all_bodies, (*change.spec_loc, "master")
            )


def _invalid(changes: Sequence[Change], rules: Rules) -> Iterable[ApiError]:
    first_index: dict[str, int] = {}
    for index, change in enumerate(changes):
        if change.drone in first_index:
            yield DuplicateDroneError(change.drone, first_index[change.drone], change.drone_loc)
        else:
            first_index[change.drone] = index
        spec = change.spec
        if spec is None:
            continue
        if spec.master == change.drone:
            yield SelfMasterError(change.drone, (*change.spec_loc, "master"))
        elif goal_distance_m(spec) < rules.min_separation_m:
            yield TooCloseError(
                change.drone,
                spec.master,
                goal_distance_m(spec),
                rules.min_separation_m,
                (*change.spec_loc, "distance_m"),
            )


def _conflicts(after: Graph, sets: Sequence[Change], rules: Rules) -> list[ApiError]:
    problems: list[ApiError] = []
    in_cycle: set[str] = set()
    seen_cycles: set[frozenset[str]] = set()
    for change in sets:
        cycle = cycle_through(after, change.drone)
        if cycle is None:
            continue
        in_cycle.update(cycle)
        if frozenset(cycle) not in seen_cycles:
            seen_cycles.add(frozenset(cycle))
            problems.append(CycleError(cycle, (*change.spec_loc, "master")))
    seen_chains: set[tuple[str, ...]] = set()
    for change in sets:
        if change.drone in in_cycle:
            continue
        up = path_to_root(after, change.drone)
        if up is None:  # hangs off a cycle that no change of this request made
            continue
        chain = tuple(up[:-1] + longest_chain_below(after, change.drone))
        if len(chain) - 1 > rules.max_chain_depth and chain not in seen_chains:
            seen_chains.add(chain)
            problems.append(
                ChainTooDeepError(chain, rules.max_chain_depth, (*change.spec_loc, "master"))
            )
    changed_order = [c.drone for c in sets]
    seen_slots: set[tuple[str, str]] = set()
    for change in sets:
        assert change.spec is not None
        slot = (change.spec.master, change.spec.side)
        if slot in seen_slots:
            continue
        seen_slots.add(slot)
        holders = [d for d, s in after.items() if (s.master, s.side) == slot]
        if len(holders) < 2:
            continue
        # who holds it first: a drone that already did, else the batch's earliest
        kept = sorted(d for d in holders if d not in changed_order)
        moved = sorted((d for d in holders if d in changed_order), key=changed_order.index)
        owner, intruder, *rest = kept + moved
        at = next(c for c in sets if c.drone == intruder)
        problems.append(
            SlotTakenError(intruder, slot[0], slot[1], [owner, *rest], (*at.spec_loc, "side"))
        )
    return problems


def cycle_through(graph: Graph, drone: str) -> list[str] | None:
    """The cycle of masters that ``drone`` is on, starting at ``drone``; None if none."""
    order: list[str] = []
    node = drone
    while node in graph:
        if node in order:
            cycle = order[order.index(node) :]
            return cycle if drone in cycle else None
        order.append(node)
        node = graph[node].master
    return None


def path_to_root(graph: Graph, drone: str) -> list[str] | None:
    """``[root, ..., drone]``, following masters up; None if they loop."""
    path = [drone]
    while path[-1] in graph:
        master = graph[path[-1]].master
        if master in path:
            return None
        path.append(master)
    return path[::-1]


def children(graph: Graph) -> dict[str, list[str]]:
    """Master -> its slaves, each list sorted (left before right, then by id)."""
    out: dict[str, list[str]] = {}
    for drone, spec in sorted(graph.items(), key=lambda kv: (kv[1].side, kv[0])):
        out.setdefault(spec.master, []).append(drone)
    return out


def longest_chain_below(graph: Graph, drone: str) -> list[str]:
    """The longest ``[drone, slave, slave's slave, ...]`` (the first one of equals)."""
    below = children(graph)
    best: list[str] = [drone]

    def walk(path: list[str]) -> None:
        nonlocal best
        if len(path) > len(best):
            best = list(path)
        for slave in below.get(path[-1], []):
            if slave not in path:
                walk([*path, slave])

    walk([drone])
    return best


def roots(graph: Graph) -> list[str]:
    """The bodies that are followed but follow nothing, sorted."""
    return sorted({s.master for s in graph.values() if s.master not in graph})


def chains(graph: Graph) -> list[list[str]]:
    """Every chain from a root to a slave that nobody follows, in a stable order."""
    below = children(graph)
    out: list[list[str]] = []

    def walk(path: list[str]) -> None:
        slaves = [s for s in below.get(path[-1], []) if s not in path]
        if not slaves and len(path) > 1:
            out.append(path)
        for slave in slaves:
            walk([*path, slave])

    for root in roots(graph):
        walk([root])
    return out


def predicted_offsets(graph: Graph) -> dict[str, tuple[str, Vec3]]:
    """Body -> (its root, where its goal midpoint lies in the root's frame), m.

    Roots sit at the origin of their own frame; drones on a cycle are left out.
    """
    out: dict[str, tuple[str, Vec3]] = {r: (r, (0.0, 0.0, 0.0)) for r in roots(graph)}
    for drone in graph:
        path = path_to_root(graph, drone)
        if path is None:
            continue
        x, y, z = 0.0, 0.0, 0.0
        for slave in path[1:]:
            spec = graph[slave]
            y += spec.length_m if spec.side == "left" else -spec.length_m
            z += spec.altitude_offset_m
        out[drone] = (path[0], (x, y, z))
    return out


def warnings_for(
    before: Graph, after: Graph, changes: Sequence[Change], rules: Rules
) -> list[FormationWarning]:
    """What is allowed but doubtful about ``after``, for the drones ``changes`` names."""
    out: list[FormationWarning] = []
    changed = {c.drone: c for c in changes}
    for change in changes:
        spec = change.spec
        if spec is None:
            followers = sorted(d for d, s in after.items() if s.master == change.drone)
            if change.drone in before and followers:
                out.append(
                    FormationWarning(
                        change.drone_loc,
                        f"'{change.drone}' is cleared and holds where it is; "
                        f"{', '.join(repr(f) for f in followers)} still follow it",
                    )
                )
            continue
        own = rules.marker_spans_m.get(change.drone)
        if own is not None and abs(own - spec.slave_length_m) > 1e-6:
            out.append(
                FormationWarning(
                    (*change.spec_loc, "slave_span_m"),
                    f"slave_span_m {spec.slave_length_m} differs from the marker_span_m "
                    f"{own} of '{change.drone}' in the fleet file: its markers cannot match "
                    f"the goal segment exactly",
                )
            )
        master_span = rules.marker_spans_m.get(spec.master)
        if master_span is not None and abs(master_span - spec.master_span_m) > 1e-6:
            out.append(
                FormationWarning(
                    (*change.spec_loc, "master_span_m"),
                    f"master_span_m {spec.master_span_m} differs from the marker_span_m "
                    f"{master_span} of '{spec.master}' in the fleet file",
                )
            )
    offsets = predicted_offsets(after)
    for a, b in combinations(sorted(offsets), 2):
        if not ({a, b} & changed.keys()) or offsets[a][0] != offsets[b][0]:
            continue
        gap = math.dist(offsets[a][1], offsets[b][1])
        if gap < rules.min_separation_m:
            at = changed[a] if a in changed and changed[a].spec is not None else changed.get(b)
            loc = (*at.spec_loc, "side") if at is not None else ("body",)
            out.append(
                FormationWarning(
                    loc,
                    f"the goals of '{a}' and '{b}' would be {gap:.3f} m apart in the "
                    f"formation under '{offsets[a][0]}', below min_separation_m "
                    f"{rules.min_separation_m}: their controllers will hover rather than close in",
                )
            )
    return out
