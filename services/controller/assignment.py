"""The slave's current assignment: live puts and deletes, plus a query at start-up.

The API puts a :class:`FormationAssignment` on ``wingman/formations/{drone}``
at every change and deletes the key when the formation is cleared; it also
answers queries on that key for processes that start later. This store
subscribes first and then asks, so nothing is missed in between; a live sample
always wins over the start-up reply, and a reply no newer than what the
subscription already said is ignored.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import zenoh
from pydantic import ValidationError

from shared.bus import Bus
from shared.models import FormationAssignment

log = logging.getLogger("wingman.controller.assignment")


class AssignmentStore:
    """The assignment in force for one drone (thread-safe).

    Args:
        drone: the slave's id; assignments for another drone are dropped.
        on_change: called (from the caller's thread) after every change.
    """

    def __init__(self, drone: str, on_change: Callable[[], None] | None = None) -> None:
        self.drone = drone
        self._on_change = on_change
        self._lock = threading.Lock()
        self._current: FormationAssignment | None = None
        self._live_revision = 0
        """The highest revision the subscription has put or cleared."""
        self._live_seen = False
        self.dropped = 0
        self._subscriber: zenoh.Subscriber | None = None

    def current(self) -> FormationAssignment | None:
        """The assignment in force, or None (idle)."""
        with self._lock:
            return self._current

    # ------------------------------------------------------------ inputs

    def put(self, payload: bytes, *, live: bool = True) -> bool:
        """A put of the key (or a query reply when ``live`` is false). True if it took effect."""
        try:
            assignment = FormationAssignment.model_validate_json(payload)
        except ValidationError as err:
            self._drop(f"malformed assignment: {err.error_count()} error(s)")
            return False
        if assignment.drone != self.drone:
            self._drop(f"assignment for {assignment.drone!r} on {self.drone!r}'s key")
            return False
        with self._lock:
            if not live and self._live_seen and assignment.revision <= self._live_revision:
                return False
            if live:
                self._live_seen = True
                self._live_revision = max(self._live_revision, assignment.revision)
            changed = self._current != assignment
            self._current = assignment
        if changed:
            log.info(
                "%s: assignment revision %d: follow %s (%s, law %s)",
                self.drone,
                assignment.revision,
                assignment.spec.master,
                assignment.spec.shape,
                assignment.spec.law,
            )
            self._changed()
        return changed

    def delete(self) -> bool:
        """The key was deleted: the formation is cleared. True if it was set."""
        with self._lock:
            self._live_seen = True
            if self._current is not None:
                self._live_revision = max(self._live_revision, self._current.revision)
            changed = self._current is not None
            self._current = None
        if changed:
            log.info("%s: assignment cleared", self.drone)
            self._changed()
        return changed

    def _drop(self, reason: str) -> None:
        with self._lock:
            self.dropped += 1
            first = self.dropped == 1
        (log.warning if first else log.debug)("%s: dropped: %s", self.drone, reason)

    def _changed(self) -> None:
        if self._on_change is not None:
            self._on_change()

    # ------------------------------------------------------------ zenoh

    def start(self, bus: Bus, query_timeout_s: float = 1.0) -> None:
        """Subscribe to the key, then ask the queryable for the assignment in force."""
        key = bus.keys.formation(self.drone)
        self._subscriber = bus.subscribe_raw(
            key, lambda _key, payload: self.put(payload), lambda _key: self.delete()
        )
        try:
            for _key, payload in bus.query_raw(key, timeout_s=query_timeout_s):
                self.put(payload, live=False)
        except Exception:
            log.exception("asking for %s failed; waiting for a live assignment", key)

    def stop(self) -> None:
        """Stop listening."""
        sub, self._subscriber = self._subscriber, None
        if sub is not None:
            sub.undeclare()
