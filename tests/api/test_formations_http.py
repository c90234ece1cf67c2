"""``/api/v1/formations`` over HTTP: every error case, with its status and message."""

from __future__ import annotations

from typing import Any

import pytest

from tests.support.api import Harness, make_fleet, problems

SQUARE = {"master": "pointer", "shape": "square"}


def put(api: Harness, drone: str, spec: dict[str, Any], **query: Any) -> Any:
    return api.client.put(f"/api/v1/formations/{drone}", json=spec, params=query)


def test_put_returns_the_stored_assignment_and_publishes_it(api: Harness) -> None:
    r = put(api, "d1", SQUARE)
    assert r.status_code == 200
    body = r.json()
    assert body["drone"] == "d1" and body["revision"] == 1 and body["assigned_by"] == "api"
    # the defaults are filled, so what is stored and sent is explicit
    assert body["spec"]["distance_m"] == 0.5 and body["spec"]["slave_span_m"] == 0.5
    assert api.client.get("/api/v1/formations/d1").json() == body
    assert [a.model_dump(mode="json") for a in api.live.assignments_put] == [body]


def test_revision_rises_on_every_change_and_only_then(api: Harness) -> None:
    assert put(api, "d1", SQUARE).json()["revision"] == 1
    assert put(api, "d1", SQUARE).json()["revision"] == 1  # the same spec is no change
    assert put(api, "d1", {**SQUARE, "side": "right"}).json()["revision"] == 2
    assert api.client.delete("/api/v1/formations/d1").status_code == 200
    assert put(api, "d1", SQUARE).json()["revision"] == 4  # the clear was change 3
    assert [a.revision for a in api.live.assignments_put] == [1, 2, 4]


def test_shape_rules_give_one_message_per_broken_rule(api: Harness) -> None:
    found = problems(put(api, "d1", {**SQUARE, "distance_m": 2.0, "slave_span_m": 1.0}), 422)
    assert [loc for loc, _, _ in found] == [("body", "distance_m"), ("body", "slave_span_m")]
    assert "a square needs distance_m = master_span_m (L = Lp)" in found[0][1]
    assert "a square needs slave_span_m = master_span_m (Lq = Lp)" in found[1][1]

    [(loc, msg, _)] = problems(put(api, "d1", {"master": "pointer", "shape": "rectangle"}), 422)
    assert loc == ("body", "distance_m") and "a rectangle needs distance_m (L)" in msg

    spec = {"master": "pointer", "shape": "trapezoid", "distance_m": 2.0, "slave_span_m": 0.5}
    [(loc, msg, _)] = problems(put(api, "d1", spec), 422)
    assert loc == ("body", "slave_span_m") and "Lq != Lp" in msg


@pytest.mark.parametrize("field", ["distance_m", "master_span_m", "slave_span_m"])
@pytest.mark.parametrize("value", [0.0, -1.5])
def test_lengths_must_be_positive(api: Harness, field: str, value: float) -> None:
    spec = {"master": "pointer", "shape": "trapezoid", "distance_m": 2.0, "slave_span_m": 0.8}
    found = problems(put(api, "d1", {**spec, field: value}), 422)
    assert found[0][0] == ("body", field)
    assert f"{field} must be a positive finite length, got {value}" in found[0][1]


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_a_422_not_a_crash(api: Harness, literal: str) -> None:
    raw = '{"master": "pointer", "shape": "rectangle", "distance_m": LITERAL}'
    raw = raw.replace("LITERAL", literal)
    r = api.client.put(
        "/api/v1/formations/d1", content=raw, headers={"Content-Type": "application/json"}
    )
    [(loc, msg, kind)] = problems(r, 422)
    assert loc == ("body", "distance_m") and kind == "finite_number" and "finite" in msg


def test_malformed_requests_name_the_field(api: Harness) -> None:
    [(loc, msg, _)] = problems(put(api, "d1", {**SQUARE, "colour": "red"}), 422)
    assert loc == ("body", "colour") and "Extra inputs" in msg
    [(loc, _, _)] = problems(put(api, "d1", {**SQUARE, "side": "up"}), 422)
    assert loc == ("body", "side")
    [(loc, _, _)] = problems(put(api, "d1", {"shape": "square"}), 422)
    assert loc == ("body", "master")
    [(loc, _, _)] = problems(put(api, "bad id!", SQUARE), 422)
    assert loc == ("path", "drone")
    [(loc, _, _)] = problems(put(api, "d1", SQUARE, dry_run="perhaps"), 422)
    assert loc == ("query", "dry_run")


def test_own_master_is_a_422(api: Harness) -> None:
    [(loc, msg, kind)] = problems(put(api, "d2", {"master": "d2", "shape": "square"}), 422)
    assert (loc, kind) == (("body", "master"), "self_master")
    assert msg == "drone 'd2' cannot be its own master"


def test_a_goal_nearer_than_min_separation_is_a_422(api: Harness) -> None:
    spec = {"master": "d1", "shape": "rectangle", "distance_m": 0.3}
    [(loc, msg, kind)] = problems(put(api, "d2", spec), 422)
    assert (loc, kind) == (("body", "distance_m"), "too_close")
    assert "0.300 m from master 'd1'" in msg and "min_separation_m of 0.5 m" in msg
    # height counts: 0.3 m aside and 0.5 m above is 0.58 m away
    assert put(api, "d2", {**spec, "altitude_offset_m": 0.5}).status_code == 200


def test_unknown_drones_and_bodies_are_404(api: Harness) -> None:
    [(loc, msg, kind)] = problems(put(api, "d9", SQUARE), 404)
    assert (loc, kind) == (("path", "drone"), "unknown_drone")
    assert msg == "no drone 'd9' in the fleet (drones: d1, d2, d3, d4)"
    [(loc, msg, kind)] = problems(put(api, "d1", {"master": "ghost", "shape": "square"}), 404)
    assert (loc, kind) == (("body", "master"), "unknown_body")
    assert "no body 'ghost' to follow" in msg and "d1, d2, d3, d4, pointer, wall" in msg
    # a non-drone body may be a master, never a slave
    assert problems(put(api, "pointer", {"master": "d1", "shape": "square"}), 404)[0][2] == (
        "unknown_drone"
    )
    for method, path in [
        ("GET", "/api/v1/formations/d9"),
        ("DELETE", "/api/v1/formations/d9"),
        ("GET", "/api/v1/drones/d9"),
        ("POST", "/api/v1/drones/d9/land"),
    ]:
        [(loc, msg, _)] = problems(api.client.request(method, path), 404)
        assert loc == ("path", "drone") and "no drone 'd9'" in msg


def test_a_drone_without_assignment_is_404(api: Harness) -> None:
    for method in ("GET", "DELETE"):
        [(loc, msg, kind)] = problems(api.client.request(method, "/api/v1/formations/d3"), 404)
        assert (loc, kind) == (("path", "drone"), "no_assignment")
        assert msg == "drone 'd3' has no formation assignment"


def test_cycles_are_409(api: Harness) -> None:
    assert put(api, "d2", {"master": "d1", "shape": "square"}).status_code == 200
    [(loc, msg, kind)] = problems(put(api, "d1", {"master": "d2", "shape": "square"}), 409)
    assert (loc, kind) == (("body", "master"), "cycle")
    assert msg == "the assignment closes a cycle of masters: d1 -> d2 -> d1"
    assert put(api, "d3", {"master": "d2", "shape": "square"}).status_code == 200
    [(_, msg, _)] = problems(put(api, "d1", {"master": "d3", "shape": "square"}), 409)
    assert msg.endswith("d1 -> d3 -> d2 -> d1")
    assert api.client.get("/api/v1/formations/d1").status_code == 404  # nothing was stored


def test_chains_deeper_than_max_chain_depth_are_409(make_api: Any) -> None:
    with make_api(fleet=make_fleet(control={"max_chain_depth": 2})) as api:
        assert put(api, "d1", SQUARE).status_code == 200
        assert put(api, "d2", {"master": "d1", "shape": "square"}).status_code == 200
        [(loc, msg, kind)] = problems(put(api, "d3", {"master": "d2", "shape": "square"}), 409)
        assert (loc, kind) == (("body", "master"), "chain_too_deep")
        assert msg == (
            "the chain pointer -> d1 -> d2 -> d3 would be 3 links deep, "
            "above the fleet's max_chain_depth of 2"
        )
        # hanging d1 (with d2 below it) off d3 is as deep, and caught at d1
        assert put(api, "d3", {**SQUARE, "side": "right"}).status_code == 200
        [(loc, msg, _)] = problems(put(api, "d1", {"master": "d3", "shape": "square"}), 409)
        assert "pointer -> d3 -> d1 -> d2" in msg


def test_two_slaves_on_one_slot_are_409(api: Harness) -> None:
    assert put(api, "d2", {"master": "d1", "shape": "square"}).status_code == 200
    [(loc, msg, kind)] = problems(put(api, "d3", {"master": "d1", "shape": "square"}), 409)
    assert (loc, kind) == (("body", "side"), "slot_taken")
    assert msg == "the left slot of 'd1' is taken by 'd2'; 'd3' cannot hold it too"
    assert put(api, "d3", {"master": "d1", "shape": "square", "side": "right"}).status_code == 200


def test_the_graph_is_shown_as_chains_from_roots(api: Harness) -> None:
    put(api, "d1", SQUARE)
    put(api, "d2", {"master": "d1", "shape": "square"})
    put(api, "d3", {"master": "d1", "shape": "rectangle", "distance_m": 1.0, "side": "right"})
    graph = api.client.get("/api/v1/formations").json()
    assert graph["chains"] == [["pointer", "d1", "d2"], ["pointer", "d1", "d3"]]
    assert graph["depth"] == 2 and graph["unassigned"] == ["d4"]
    [root] = graph["roots"]
    assert (root["body"], root["kind"], root["side"]) == ("pointer", "body", None)
    [d1] = root["slaves"]
    assert [(s["body"], s["side"], s["shape"]) for s in d1["slaves"]] == [
        ("d2", "left", "square"),
        ("d3", "right", "rectangle"),
    ]
    assert sorted(graph["assignments"]) == ["d1", "d2", "d3"]


def test_delete_sends_hover_then_clears(api: Harness) -> None:
    put(api, "d1", SQUARE)
    r = api.client.delete("/api/v1/formations/d1")
    assert r.status_code == 200
    assert r.json()["changes"] == [
        {"drone": "d1", "action": "clear", "revision": None, "assignment": None}
    ]
    [hover] = api.live.commands
    assert (hover.drone, hover.mode, hover.source) == ("d1", "hover", "api")
    assert api.live.clears == ["d1"]
    assert api.client.get("/api/v1/formations/d1").status_code == 404


def test_a_clear_needs_zenoh_and_changes_nothing_without_it(api: Harness) -> None:
    put(api, "d1", SQUARE)
    api.live.connected = False
    [(_, msg, kind)] = problems(api.client.delete("/api/v1/formations/d1"), 503)
    assert kind == "not_connected" and "nothing was sent" in msg
    assert api.client.get("/api/v1/formations/d1").status_code == 200
    # a set is stored while Zenoh is down, and goes out when it comes back
    assert put(api, "d2", {"master": "d1", "shape": "square"}).status_code == 200


def test_a_clear_warns_about_the_slaves_left_behind(api: Harness) -> None:
    put(api, "d1", SQUARE)
    put(api, "d2", {"master": "d1", "shape": "square"})
    [warning] = api.client.delete("/api/v1/formations/d1").json()["warnings"]
    assert warning["msg"] == "'d1' is cleared and holds where it is; 'd2' still follow it"


# --- batches ------------------------------------------------------------------------------


def batch(api: Harness, items: list[dict[str, Any]], **query: Any) -> Any:
    return api.client.put("/api/v1/formations", json=items, params=query)


def test_a_chain_is_reordered_in_one_step(api: Harness) -> None:
    items = [
        {"drone": "d1", "spec": SQUARE},
        {"drone": "d2", "spec": {"master": "d1", "shape": "square"}},
        {"drone": "d3", "spec": {"master": "d2", "shape": "square"}},
    ]
    assert batch(api, items).status_code == 200
    # reversed: pointer -> d3 -> d2 -> d1; one by one, d3's first step would take d1's slot
    assert problems(put(api, "d3", SQUARE), 409)[0][2] == "slot_taken"
    reverse = [
        {"drone": "d3", "spec": SQUARE},
        {"drone": "d2", "spec": {"master": "d3", "shape": "square"}},
        {"drone": "d1", "spec": {"master": "d2", "shape": "square"}},
    ]
    r = batch(api, reverse)
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["applied"] and not plan["dry_run"]
    assert [(c["drone"], c["action"], c["revision"]) for c in plan["changes"]] == [
        ("d3", "set", 2),
        ("d2", "set", 2),
        ("d1", "set", 2),
    ]
    assert api.client.get("/api/v1/formations").json()["chains"] == [["pointer", "d3", "d2", "d1"]]


def test_one_step_cycle_check_is_what_the_batch_avoids(api: Harness) -> None:
    batch(
        api,
        [
            {"drone": "d1", "spec": SQUARE},
            {"drone": "d2", "spec": {"master": "d1", "shape": "square"}},
        ],
    )
    [(_, msg, _)] = problems(put(api, "d1", {"master": "d2", "shape": "square"}), 409)
    assert "cycle" in msg


def test_a_batch_is_all_or_nothing(api: Harness) -> None:
    put(api, "d1", SQUARE)
    before = api.client.get("/api/v1/formations").json()
    published = len(api.live.assignments_put)
    items = [
        {"drone": "d2", "spec": {"master": "d1", "shape": "square"}},
        {"drone": "d3", "spec": {"master": "d2", "shape": "square"}},
        {"drone": "d4", "spec": {"master": "d2", "shape": "square"}},  # d3's slot
    ]
    [(loc, msg, kind)] = problems(batch(api, items), 409)
    assert (loc, kind) == (("body", 2, "spec", "side"), "slot_taken")
    assert "the left slot of 'd2' is taken by 'd3'" in msg
    assert api.client.get("/api/v1/formations").json() == before
    assert len(api.live.assignments_put) == published


def test_batch_errors_name_the_item(api: Harness) -> None:
    items = [
        {"drone": "d1", "spec": SQUARE},
        {"drone": "d9", "spec": SQUARE},
        {"drone": "d2", "spec": {"master": "ghost", "shape": "square"}},
    ]
    found = problems(batch(api, items), 404)
    assert [(loc, kind) for loc, _, kind in found] == [
        (("body", 1, "drone"), "unknown_drone"),
        (("body", 2, "spec", "master"), "unknown_body"),
    ]
    dup = [{"drone": "d1", "spec": SQUARE}, {"drone": "d1", "spec": SQUARE}]
    [(loc, msg, _)] = problems(batch(api, dup), 422)
    assert loc == ("body", 1, "drone") and "already assigned by item 0" in msg
    [(loc, _, _)] = problems(
        batch(api, [{"drone": "d1", "spec": {"master": "d1", "shape": "square"}}]), 422
    )
    assert loc == ("body", 0, "spec", "master")
    [(loc, _, _)] = problems(batch(api, [{"drone": "d1", "spec": {"shape": "square"}}]), 422)
    assert loc == ("body", 0, "spec", "master")
    assert problems(batch(api, {"drone": "d1"}), 422)  # type: ignore[arg-type]  # not a list: the test


def test_a_batch_clears_with_a_null_spec_and_replace_clears_the_rest(api: Harness) -> None:
    batch(
        api,
        [
            {"drone": "d1", "spec": SQUARE},
            {"drone": "d2", "spec": {"master": "pointer", "shape": "square", "side": "right"}},
        ],
    )
    plan = batch(api, [{"drone": "d1", "spec": None}]).json()
    assert [(c["drone"], c["action"]) for c in plan["changes"]] == [("d1", "clear")]
    assert sorted(plan["graph"]["assignments"]) == ["d2"]
    plan = batch(api, [{"drone": "d3", "spec": SQUARE}], replace=True).json()
    assert [(c["drone"], c["action"]) for c in plan["changes"]] == [("d3", "set"), ("d2", "clear")]
    assert sorted(plan["graph"]["assignments"]) == ["d3"]
    assert api.live.clears == ["d1", "d2"]


# --- dry runs -----------------------------------------------------------------------------


def test_dry_run_shows_the_result_and_changes_nothing(api: Harness) -> None:
    put(api, "d1", SQUARE)
    published = len(api.live.assignments_put)
    r = put(api, "d3", {"master": "d1", "shape": "square", "side": "right"}, dry_run=True)
    assert r.status_code == 200
    plan = r.json()
    assert plan["dry_run"] and not plan["applied"]
    [change] = plan["changes"]
    assert (change["drone"], change["action"], change["revision"]) == ("d3", "set", 1)
    assert plan["graph"]["chains"] == [["pointer", "d1", "d3"]]
    # d1 is 0.5 m left of the pointer, d3 0.5 m right of d1: d3's goal is on the pointer
    [warning] = plan["warnings"]
    assert warning["loc"] == ["body", "side"]
    assert "the goals of 'd3' and 'pointer' would be 0.000 m apart" in warning["msg"]
    assert api.client.get("/api/v1/formations/d3").status_code == 404
    assert len(api.live.assignments_put) == published


def test_dry_run_reports_the_same_errors(api: Harness) -> None:
    put(api, "d2", {"master": "d1", "shape": "square"})
    assert problems(put(api, "d1", {"master": "d2", "shape": "square"}, dry_run=True), 409)
    items = [{"drone": "d1", "spec": {"master": "d1", "shape": "square"}}]
    assert problems(batch(api, items, dry_run=True), 422)


def test_spans_given_that_differ_from_the_fleet_file_are_warned_of(api: Harness) -> None:
    spec = {
        "master": "wall",
        "shape": "trapezoid",
        "distance_m": 2.0,
        "master_span_m": 0.5,
        "slave_span_m": 0.8,
    }
    for dry_run in (True, False):
        plan = batch(api, [{"drone": "d1", "spec": spec}], dry_run=dry_run).json()
        locs = {tuple(w["loc"]): w["msg"] for w in plan["warnings"]}
        slave = locs[("body", 0, "spec", "slave_span_m")]
        assert "differs from the marker_span_m 0.5 of 'd1'" in slave
        assert "marker_span_m 1.0 of 'wall'" in locs[("body", 0, "spec", "master_span_m")]


def test_a_master_span_left_out_is_the_masters_marker_span(api: Harness) -> None:
    spec = {"master": "wall", "shape": "trapezoid", "distance_m": 2.0, "slave_span_m": 0.8}
    plan = batch(api, [{"drone": "d1", "spec": spec}]).json()
    assert plan["changes"][0]["assignment"]["spec"]["master_span_m"] == 1.0
    assert [w["loc"][-1] for w in plan["warnings"]] == ["slave_span_m"]
    # a square needs no numbers: L = Lq = Lp = the wall's 1.0 m
    r = api.client.put(
        "/api/v1/formations/d2", json={"master": "wall", "shape": "square", "side": "right"}
    )
    spec_out = r.json()["spec"]
    assert (spec_out["distance_m"], spec_out["master_span_m"], spec_out["slave_span_m"]) == (
        1.0,
        1.0,
        1.0,
    )


def test_concurrent_changes_cannot_make_a_cycle_together(api: Harness) -> None:
    from concurrent.futures import ThreadPoolExecutor

    specs = [("d1", "d2"), ("d2", "d1")] * 10

    def attempt(pair: tuple[str, str]) -> int:
        drone, master = pair
        r = api.client.put(
            f"/api/v1/formations/{drone}", json={"master": master, "shape": "square"}
        )
        return r.status_code

    with ThreadPoolExecutor(max_workers=8) as pool:
        codes = list(pool.map(attempt, specs))
    assert set(codes) <= {200, 409} and 409 in codes
    graph = api.client.get("/api/v1/formations").json()
    assert len(graph["assignments"]) == 1  # one of the two, never both
