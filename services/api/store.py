"""The API's SQLite store: current assignments, revision counters and the audit log.

Every change is one transaction (``BEGIN IMMEDIATE`` ... ``COMMIT``): a batch
is written whole or not at all, and a write that fails is rolled back and
raised as :class:`~services.api.errors.StoreWriteError`, never reported as done.
The file is opened in WAL mode with ``synchronous=FULL``, so a committed change
survives a crash of the process or the host.

Tables:

* ``assignments(drone, revision, assignment)``: the current FormationAssignment
  of each slave, as JSON;
* ``revisions(drone, last)``: the last revision of each drone; a clear takes one
  too, and the counter outlives the assignment, so a revision never repeats;
* ``meta``: the schema version, the ``run`` that the assignments in force belong to,
  and the ``previous`` set (kept when a new run started; ``restore`` re-applies it);
* ``audit(id, at_ns, actor, action, drone, old, new, batch)``: one row per change
  ('set', 'clear') and per command ('command'), ``old`` -> ``new`` as JSON.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, Field

from services.api.errors import StoreWriteError
from shared.models import FormationAssignment, FormationSpec
from shared.models.base import BodyId

SCHEMA_VERSION = 1
AuditAction = Literal["set", "clear", "command"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS assignments (
    drone TEXT PRIMARY KEY,
    revision INTEGER NOT NULL,
    assignment TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS revisions (drone TEXT PRIMARY KEY, last INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS audit (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    at_ns INTEGER NOT NULL,
    actor TEXT NOT NULL,
    action TEXT NOT NULL,
    drone TEXT NOT NULL,
    old TEXT,
    new TEXT,
    batch TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS audit_drone ON audit (drone, id);
"""


class AuditEntry(BaseModel):
    """One row of the audit log: when, who, what, old -> new."""

    id: int = Field(ge=1)
    at_ns: int = Field(ge=0, description="when, ns since the Unix epoch")
    actor: str = Field(description="who")
    action: AuditAction
    drone: BodyId
    old: dict[str, Any] | None = Field(description="the assignment (or state) before")
    new: dict[str, Any] | None = Field(description="the assignment (or command) after")
    batch: str = Field(description="rows written by one request share this id")


class Store:
    """One SQLite file, used from many threads (one connection behind a lock)."""

    def __init__(self, path: Path, *, busy_timeout_s: float = 5.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._conn = sqlite3.connect(
            self.path, timeout=busy_timeout_s, isolation_level=None, check_same_thread=False
        )
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=FULL")
        with self._transaction("create the schema"):
            for statement in _SCHEMA.split(";"):
                if statement.strip():
                    self._conn.execute(statement)
            self._conn.execute(
                "INSERT OR IGNORE INTO meta (key, value) VALUES ('schema_version', ?)",
                (str(SCHEMA_VERSION),),
            )

    def close(self) -> None:
        """Close the file (idempotent)."""
        with self._lock:
            self._conn.close()

    def ping(self) -> bool:
        """Whether the file answers a read."""
        try:
            with self._lock:
                self._conn.execute("SELECT 1").fetchone()
        except sqlite3.Error:
            return False
        return True

    @contextmanager
    def _transaction(self, what: str) -> Iterator[None]:
        with self._lock:
            try:
                self._conn.execute("BEGIN IMMEDIATE")
            except sqlite3.Error as err:
                raise StoreWriteError(what, str(err)) from err
            try:
                yield
                self._conn.execute("COMMIT")
            except BaseException as err:
                if self._conn.in_transaction:
                    self._conn.execute("ROLLBACK")
                if isinstance(err, sqlite3.Error):
                    raise StoreWriteError(what, str(err)) from err
                raise

    def assignments(self) -> dict[str, FormationAssignment]:
        """Every stored assignment, by drone."""
        with self._lock:
            rows = self._conn.execute(
                "SELECT drone, assignment FROM assignments ORDER BY drone"
            ).fetchall()
        return {drone: FormationAssignment.model_validate_json(text) for drone, text in rows}

    def run(self) -> str | None:
        """The id of the ``wingman up`` run that the assignments in force belong to."""
        with self._lock:
            row = self._conn.execute("SELECT value FROM meta WHERE key = 'run'").fetchone()
        return row[0] if row else None

    def adopt_run(self, run: str) -> None:
        """Mark the assignments in force as the ones of ``run`` (a restart keeps them)."""
        with self._transaction(f"adopt run {run}"):
            self._set_meta("run", run)

    def start_run(self, run: str, *, actor: str, at_ns: int) -> list[FormationAssignment]:
        """A new run starts with no formation in force: the assignments in force are kept
        as the previous set (see :meth:`previous`) and cleared, in one transaction.
        Returns the set kept (empty when nothing was in force; the earlier set then stays)."""
        kept = self.assignments()
        with self._transaction(f"start run {run}"):
            if kept:
                self._set_meta(
                    "previous", json.dumps([a.model_dump(mode="json") for a in kept.values()])
                )
            for drone, old in kept.items():
                self._next_revision(drone)
                self._conn.execute("DELETE FROM assignments WHERE drone = ?", (drone,))
                self._audit(
                    at_ns=at_ns,
                    actor=actor,
                    action="clear",
                    drone=drone,
                    old=old.model_dump(mode="json"),
                    new=None,
                    batch=f"run:{run}",
                )
            self._set_meta("run", run)
        return list(kept.values())

    def previous(self) -> list[FormationAssignment]:
        """The set in force when the last new run started (what ``restore`` re-applies)."""
        with self._lock:
            row = self._conn.execute("SELECT value FROM meta WHERE key = 'previous'").fetchone()
        return [FormationAssignment.model_validate(a) for a in json.loads(row[0])] if row else []

    def last_revisions(self) -> dict[str, int]:
        """The last revision given to each drone, cleared ones included."""
        with self._lock:
            return dict(self._conn.execute("SELECT drone, last FROM revisions").fetchall())

    def apply(
        self,
        changes: Sequence[tuple[str, FormationSpec | None]],
        *,
        actor: str,
        at_ns: int,
    ) -> dict[str, FormationAssignment | None]:
        """Write ``changes`` (drone -> spec, or None to clear) in one transaction.

        Each set gets the drone's next revision. Returns drone -> the new
        assignment (None for a clear). Raises StoreWriteError, having changed
        nothing, if any part of the write fails.
        """
        batch = uuid.uuid4().hex
        out: dict[str, FormationAssignment | None] = {}
        with self._transaction(f"write {len(changes)} formation change(s)"):
            for drone, spec in changes:
                old = self._current(drone)
                if spec is None:
                    self._next_revision(drone)  # a clear is a change too
                    self._conn.execute("DELETE FROM assignments WHERE drone = ?", (drone,))
                    new = None
                else:
                    revision = self._next_revision(drone)
                    new = FormationAssignment(
                        drone=drone,
                        revision=revision,
                        spec=spec,
                        assigned_at_ns=at_ns,
                        assigned_by=actor,
                    )
                    self._conn.execute(
                        "INSERT INTO assignments (drone, revision, assignment) VALUES (?, ?, ?) "
                        "ON CONFLICT (drone) DO UPDATE SET revision = excluded.revision, "
                        "assignment = excluded.assignment",
                        (drone, revision, new.model_dump_json()),
                    )
                self._audit(
                    at_ns=at_ns,
                    actor=actor,
                    action="clear" if spec is None else "set",
                    drone=drone,
                    old=old.model_dump(mode="json") if old else None,
                    new=new.model_dump(mode="json") if new else None,
                    batch=batch,
                )
                out[drone] = new
        return out

    def record_command(
        self, *, drone: str, command: dict[str, Any], actor: str, at_ns: int, batch: str
    ) -> None:
        """Log a command that was sent."""
        with self._transaction(f"log a command to {drone}"):
            self._audit(
                at_ns=at_ns,
                actor=actor,
                action="command",
                drone=drone,
                old=None,
                new=command,
                batch=batch,
            )

    def audit(
        self, *, drone: str | None = None, limit: int = 100, before_id: int | None = None
    ) -> list[AuditEntry]:
        """Audit rows, newest first."""
        query = "SELECT id, at_ns, actor, action, drone, old, new, batch FROM audit WHERE 1=1"
        params: list[Any] = []
        if drone is not None:
            query += " AND drone = ?"
            params.append(drone)
        if before_id is not None:
            query += " AND id < ?"
            params.append(before_id)
        query += " ORDER BY id DESC LIMIT ?"
        params.append(limit)
        with self._lock:
            rows = self._conn.execute(query, params).fetchall()
        return [
            AuditEntry(
                id=row[0],
                at_ns=row[1],
                actor=row[2],
                action=row[3],
                drone=row[4],
                old=json.loads(row[5]) if row[5] is not None else None,
                new=json.loads(row[6]) if row[6] is not None else None,
                batch=row[7],
            )
            for row in rows
        ]

    # -- inside a transaction ------------------------------------------------------------

    def _current(self, drone: str) -> FormationAssignment | None:
        row = self._conn.execute(
            "SELECT assignment FROM assignments WHERE drone = ?", (drone,)
        ).fetchone()
        return FormationAssignment.model_validate_json(row[0]) if row else None

    def _set_meta(self, key: str, value: str) -> None:
        self._conn.execute(
            "INSERT INTO meta (key, value) VALUES (?, ?) "
            "ON CONFLICT (key) DO UPDATE SET value = excluded.value",
            (key, value),
        )

    def _next_revision(self, drone: str) -> int:
        row = self._conn.execute("SELECT last FROM revisions WHERE drone = ?", (drone,)).fetchone()
        revision = (row[0] if row else 0) + 1
        self._conn.execute(
            "INSERT INTO revisions (drone, last) VALUES (?, ?) "
            "ON CONFLICT (drone) DO UPDATE SET last = excluded.last",
            (drone, revision),
        )
        return revision

    def _audit(
        self,
        *,
        at_ns: int,
        actor: str,
        action: AuditAction,
        drone: str,
        old: dict[str, Any] | None,
        new: dict[str, Any] | None,
        batch: str,
    ) -> None:
        self._conn.execute(
            "INSERT INTO audit (at_ns, actor, action, drone, old, new, batch) "
            "VALUES (?, ?, ?, ?, ?, ?, ?)",
            (
                at_ns,
                actor,
                action,
                drone,
                json.dumps(old) if old is not None else None,
                json.dumps(new) if new is not None else None,
                batch,
            ),
        )
