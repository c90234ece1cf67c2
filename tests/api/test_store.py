"""The SQLite store: transactions, failures that are not reported as done, restarts."""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Any

import pytest

from services.api.errors import StoreWriteError
from services.api.store import Store
from shared.models import FormationSpec
from tests.support.api import Harness, problems

SQUARE = {"master": "pointer", "shape": "square"}


def test_changes_and_their_audit_survive_a_reopen(tmp_path: Path) -> None:
    store = Store(tmp_path / "db.sqlite3")
    spec = FormationSpec(master="pointer", shape="square")
    store.apply([("d1", spec)], actor="alice", at_ns=10)
    store.apply([("d1", spec.model_copy(update={"side": "right"}))], actor="bob", at_ns=20)
    store.apply([("d1", None), ("d2", spec)], actor="carol", at_ns=30)
    store.close()

    store = Store(tmp_path / "db.sqlite3")
    assert {d: a.revision for d, a in store.assignments().items()} == {"d2": 1}
    assert store.last_revisions() == {"d1": 3, "d2": 1}
    entries = store.audit()
    assert [(e.actor, e.action, e.drone) for e in entries] == [
        ("carol", "set", "d2"),
        ("carol", "clear", "d1"),
        ("bob", "set", "d1"),
        ("alice", "set", "d1"),
    ]
    bob = entries[2]
    assert bob.old is not None and bob.new is not None
    assert (bob.old["spec"]["side"], bob.new["spec"]["side"]) == ("left", "right")
    assert (bob.old["revision"], bob.new["revision"]) == (1, 2)
    assert entries[1].new is None and entries[0].old is None
    assert entries[0].batch == entries[1].batch != bob.batch
    assert [e.drone for e in store.audit(drone="d1", limit=2)] == ["d1", "d1"]
    assert [e.actor for e in store.audit(before_id=entries[1].id)] == ["bob", "alice"]
    store.close()


def test_a_failed_write_is_rolled_back_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = Store(tmp_path / "db.sqlite3")
    spec = FormationSpec(master="pointer", shape="square")
    calls = 0
    real = store._audit

    def failing(**kw: Any) -> None:
        nonlocal calls
        calls += 1
        if calls == 2:
            raise sqlite3.OperationalError("disk I/O error")
        real(**kw)

    monkeypatch.setattr(store, "_audit", failing)
    with pytest.raises(StoreWriteError) as info:
        store.apply([("d1", spec), ("d2", spec)], actor="t", at_ns=1)
    assert "disk I/O error" in str(info.value) and "nothing was changed" in str(info.value)
    assert store.assignments() == {} and store.audit() == [] and store.last_revisions() == {}
    store.close()


def test_a_locked_database_is_a_503_and_nothing_changes(make_api: Any, tmp_path: Path) -> None:
    db = tmp_path / "wingman.sqlite3"
    with make_api(db_path=db) as api:
        assert api.client.put("/api/v1/formations/d1", json=SQUARE).status_code == 200
        published = len(api.live.assignments_put)
        api.client.app.state.wingman.store._conn.execute("PRAGMA busy_timeout = 100")
        other = sqlite3.connect(db, isolation_level=None)
        other.execute("BEGIN EXCLUSIVE")
        try:
            r = api.client.put("/api/v1/formations/d2", json={"master": "d1", "shape": "square"})
            [(_, msg, kind)] = problems(r, 503)
            assert kind == "store_write_failed"
            assert "database is locked" in msg and "nothing was changed" in msg
        finally:
            other.execute("ROLLBACK")
            other.close()
        assert api.client.get("/api/v1/formations/d2").status_code == 404
        assert len(api.live.assignments_put) == published
        # and once the lock is gone, the same request works
        r = api.client.put("/api/v1/formations/d2", json={"master": "d1", "shape": "square"})
        assert r.status_code == 200 and r.json()["revision"] == 1


def test_restart_restores_and_republishes(make_api: Any) -> None:
    with make_api() as api:
        api.client.put("/api/v1/formations/d1", json=SQUARE)
        api.client.put("/api/v1/formations/d2", json={"master": "d1", "shape": "square"})
        graph = api.client.get("/api/v1/formations").json()
        audit = api.client.get("/api/v1/audit").json()
    with make_api() as again:
        assert again.client.get("/api/v1/formations").json() == graph
        assert again.client.get("/api/v1/audit").json() == audit
        assert sorted(a.drone for a in again.live.assignments_put) == ["d1", "d2"]


def test_commands_are_logged(api: Harness) -> None:
    api.client.post("/api/v1/drones/d2/takeoff", headers={"X-Wingman-Actor": "ops"})
    [entry] = api.client.get("/api/v1/audit", params={"drone": "d2"}).json()
    assert (entry["action"], entry["actor"], entry["new"]["mode"]) == ("command", "ops", "takeoff")
