"""Tests of services.controller.assignment without Zenoh: ordering of live samples and replies."""

from __future__ import annotations

from services.controller.assignment import AssignmentStore
from shared.models import FormationAssignment, FormationSpec

SPEC = FormationSpec(master="pointer", shape="square")


def payload(rev: int, drone: str = "d1", master: str = "pointer") -> bytes:
    return (
        FormationAssignment(
            drone=drone,
            revision=rev,
            spec=SPEC.model_copy(update={"master": master}),
            assigned_at_ns=1,
            assigned_by="t",
        )
        .model_dump_json()
        .encode()
    )


def test_put_and_delete() -> None:
    changes: list[int] = []
    store = AssignmentStore("d1", on_change=lambda: changes.append(1))
    assert store.current() is None
    assert store.put(payload(1))
    assert store.current().revision == 1
    assert not store.put(payload(1))  # the same again: no change
    assert store.delete()
    assert store.current() is None
    assert not store.delete()
    assert len(changes) == 2


def test_live_sample_wins_over_an_older_reply() -> None:
    store = AssignmentStore("d1")
    store.put(payload(3, master="d2"))
    assert not store.put(payload(2), live=False)
    assert store.current().spec.master == "d2"
    # A reply newer than anything live is taken.
    assert store.put(payload(4), live=False)


def test_a_delete_is_not_undone_by_a_late_reply() -> None:
    store = AssignmentStore("d1")
    store.put(payload(5))
    store.delete()
    assert not store.put(payload(5), live=False)
    assert store.current() is None


def test_reply_before_any_live_sample_is_taken() -> None:
    store = AssignmentStore("d1")
    assert store.put(payload(9), live=False)
    # A live put with a lower revision (say, the API restarted) still wins.
    assert store.put(payload(1, master="d3"))
    assert store.current().spec.master == "d3"


def test_malformed_and_foreign_assignments_are_dropped_and_counted() -> None:
    store = AssignmentStore("d1")
    assert not store.put(b"junk")
    assert not store.put(b'{"v": 1}')
    assert not store.put(payload(1, drone="d2"))
    assert store.dropped == 3
    assert store.current() is None
