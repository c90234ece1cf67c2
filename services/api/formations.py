"""Formation assignments: check, store, publish. The routes only translate to this.

One lock orders every change, so that the check of the graph, the write to the
store, the in-memory copy and the publication happen as one step: two requests
can never both pass the check and together make a cycle.

A change is published only after its transaction has committed. While Zenoh is
down a set is still stored and goes out when the session comes up (every
assignment is republished then); a clear needs the session, because the drone
must be told to hover, and is refused with 503 until it is up.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from typing import Literal

from services.api import formation_graph as fg
from services.api.commands import CommandService
from services.api.errors import (
    NoAssignmentError,
    NoPreviousSetError,
    NotConnectedError,
    UnavailableError,
    UnknownDroneError,
)
from services.api.goals import goals_of, poses_of
from services.api.live import Live
from services.api.metrics import ApiMetrics
from services.api.schemas import (
    ChangeOut,
    FormationGraph,
    FormationNode,
    FormationPlanOut,
    WarningOut,
)
from services.api.store import Store
from shared.fleet import Fleet
from shared.models import FormationAssignment

log = logging.getLogger("wingman.api.formations")


class FormationService:
    """The assignments in force, and every change to them."""

    def __init__(
        self,
        fleet: Fleet,
        store: Store,
        live: Live,
        commands: CommandService,
        metrics: ApiMetrics,
        *,
        clock: Callable[[], int] = time.time_ns,
    ) -> None:
        self.fleet = fleet
        self.rules = fg.Rules.from_fleet(fleet)
        self._store = store
        self._live = live
        self._commands = commands
        self._metrics = metrics
        self._clock = clock
        self._lock = threading.RLock()
        self._current: dict[str, FormationAssignment] = {}

    # -- reading -------------------------------------------------------------------------

    def restore(self, *, run: str | None = None, keep: bool = False) -> list[FormationAssignment]:
        """Load the assignments in force (at start-up); log any the fleet file no longer fits.

        ``run`` is the id of the ``wingman up`` that started this process (None when
        started on its own). A run the store has not seen is a fresh start: it begins
        with no formation in force, the earlier set kept for :meth:`restore_previous`.
        The same run (a restart inside a running graph), no run, or ``keep`` (``wingman
        up --restore``) restores the set.
        """
        if run is not None and keep:
            self._store.adopt_run(run)
        elif run is not None and self._store.run() != run:
            kept = self._store.start_run(run, actor="wingman up", at_ns=self._clock())
            if kept:
                log.info(
                    "a new run: the previous run's %d formation(s) are not in force "
                    "(`wingman formation restore` re-applies them): %s",
                    len(kept),
                    describe(kept),
                )
        with self._lock:
            self._current = self._store.assignments()
            restored = list(self._current.values())
        specs = {d: a.spec for d, a in self._current.items()}
        for drone, spec in specs.items():
            if drone not in self.rules.drones:
                log.warning("stored assignment of '%s': no such drone in the fleet file", drone)
            if spec.master not in self.rules.all_bodies:
                log.warning(
                    "stored assignment of '%s': its master '%s' is not in the fleet file",
                    drone,
                    spec.master,
                )
        if restored:
            log.info(
                "restored %d formation(s) from %s, in force: %s",
                len(restored),
                self._store.path,
                describe(restored),
            )
        else:
            log.info("no formation in force")
        return restored

    def restore_previous(self, *, actor: str, dry_run: bool = False) -> FormationPlanOut:
        """Re-apply the set that was in force when the current run started."""
        previous = self._store.previous()
        if not previous:
            raise NoPreviousSetError()
        return self.apply(
            [fg.Change(a.drone, a.spec) for a in previous], actor=actor, dry_run=dry_run
        )

    def current(self) -> list[FormationAssignment]:
        """Every assignment in force (safe from any thread)."""
        with self._lock:
            return list(self._current.values())

    def assignment_of(self, drone: str) -> FormationAssignment | None:
        with self._lock:
            return self._current.get(drone)

    def get(self, drone: str) -> FormationAssignment:
        """The drone's assignment; 404-kind errors when it is unknown or has none."""
        self._known(drone)
        found = self.assignment_of(drone)
        if found is None:
            raise NoAssignmentError(drone)
        return found

    def graph(self) -> FormationGraph:
        """Every assignment, as chains from the roots."""
        with self._lock:
            assignments = dict(self._current)
        return graph_out(assignments, self.rules)

    # -- changing ------------------------------------------------------------------------

    def changes_from(self, requested: Sequence[fg.Requested]) -> list[fg.Change]:
        """A request's specs, validated with the fleet file's spans (:func:`fg.changes_from`)."""
        return fg.changes_from(requested, self.rules)

    def apply(
        self,
        changes: Sequence[fg.Change],
        *,
        actor: str,
        dry_run: bool = False,
        replace: bool = False,
    ) -> FormationPlanOut:
        """Check ``changes`` as a whole, then store and publish them, all or nothing.
        (A request's specs become changes by :func:`fg.changes_from`, which fills the
        spans they leave out from the fleet file.)"""
        with self._lock:
            specs = {d: a.spec for d, a in self._current.items()}
            plan = fg.plan(specs, changes, self.rules, replace=replace)
            if dry_run:
                return self._plan_out(plan, self._preview(plan, actor), dry_run=True)
            if any(spec is None for spec in plan.effective.values()) and not self._live.ready:
                raise NotConnectedError("clear an assignment (the drone must be told to hover)")
            written = self._store.apply(
                list(plan.effective.items()), actor=actor, at_ns=self._clock()
            )
            for drone, assignment in written.items():
                if assignment is None:
                    self._current.pop(drone, None)
                else:
                    self._current[drone] = assignment
            for drone, assignment in written.items():
                if assignment is None:
                    self._clear_live(drone, actor)
                else:
                    self._live.publish_assignment(assignment)
                self._metrics.formation_changes.labels(
                    "clear" if assignment is None else "set"
                ).inc()
            return self._plan_out(plan, written, dry_run=False)

    def clear(self, drone: str, *, actor: str) -> FormationPlanOut:
        """Clear the drone's assignment: it hovers where it is."""
        self._known(drone)
        if self.assignment_of(drone) is None:
            raise NoAssignmentError(drone)
        return self.apply([fg.Change(drone, None)], actor=actor)

    # -- helpers -------------------------------------------------------------------------

    def _known(self, drone: str) -> None:
        if drone not in self.rules.drones:
            raise UnknownDroneError(drone, self.rules.drones)

    def _clear_live(self, drone: str, actor: str) -> None:
        try:
            self._commands.send(drone, "hover", actor=actor)
        except UnavailableError as err:  # Zenoh down, or no gateway to fly the drone
            log.error("'%s' cleared but its hover command could not be sent: %s", drone, err)
        self._live.publish_clear(drone)

    def _preview(self, plan: fg.Plan, actor: str) -> dict[str, FormationAssignment | None]:
        revisions = self._store.last_revisions()
        now = self._clock()
        return {
            drone: None
            if spec is None
            else FormationAssignment(
                drone=drone,
                revision=revisions.get(drone, 0) + 1,
                spec=spec,
                assigned_at_ns=now,
                assigned_by=actor,
            )
            for drone, spec in plan.effective.items()
        }

    def _plan_out(
        self,
        plan: fg.Plan,
        changed: dict[str, FormationAssignment | None],
        *,
        dry_run: bool,
    ) -> FormationPlanOut:
        after: dict[str, FormationAssignment] = {}
        for drone in plan.after:
            if drone in changed:
                new = changed[drone]
                if new is not None:
                    after[drone] = new
            else:
                after[drone] = self._current[drone]
        changes = []
        for drone in plan.requested:
            if drone in plan.effective:
                assignment = changed.get(drone)
                action: Literal["set", "clear", "unchanged"] = (
                    "clear" if plan.effective[drone] is None else "set"
                )
            else:
                assignment, action = after.get(drone), "unchanged"
            changes.append(
                ChangeOut(
                    drone=drone,
                    action=action,
                    revision=assignment.revision if assignment else None,
                    assignment=assignment,
                )
            )
        return FormationPlanOut(
            dry_run=dry_run,
            applied=not dry_run,
            changes=changes,
            warnings=[WarningOut(loc=list(w.loc), msg=w.message) for w in plan.warnings],
            graph=graph_out(after, self.rules),
            goals=goals_of(
                ((d, a.spec) for d, a in after.items()), poses_of(self._live.state.snapshot())
            ),
        )


def describe(assignments: Sequence[FormationAssignment]) -> str:
    """'d2 -> d1 (square, left), d3 -> d2 (rectangle, right)'."""
    return ", ".join(
        f"{a.drone} -> {a.spec.master} ({a.spec.shape}, {a.spec.side})"
        for a in sorted(assignments, key=lambda a: a.drone)
    )


def graph_out(assignments: dict[str, FormationAssignment], rules: fg.Rules) -> FormationGraph:
    """The formation graph as the API shows it."""
    specs = {d: a.spec for d, a in assignments.items()}
    below = fg.children(specs)

    def node(body: str, seen: frozenset[str]) -> FormationNode:
        assignment = assignments.get(body)
        return FormationNode(
            body=body,
            kind="drone" if body in rules.drones or body in assignments else "body",
            side=assignment.spec.side if assignment else None,
            shape=assignment.spec.shape if assignment else None,
            revision=assignment.revision if assignment else None,
            slaves=[node(s, seen | {body}) for s in below.get(body, []) if s not in seen],
        )

    chains = fg.chains(specs)
    involved = {b for chain in chains for b in chain}
    return FormationGraph(
        roots=[node(root, frozenset()) for root in fg.roots(specs)],
        chains=chains,
        depth=max((len(c) - 1 for c in chains), default=0),
        unassigned=[d for d in rules.drones if d not in involved],
        assignments=dict(sorted(assignments.items())),
    )
