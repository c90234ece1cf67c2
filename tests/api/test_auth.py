"""The bearer token: every mutating route refuses a request without it (401)."""

from __future__ import annotations

from typing import Any

import pytest

from tests.support.api import TOKEN, Harness, problems

SQUARE = {"master": "pointer", "shape": "square"}
MUTATING = {"put", "post", "delete", "patch"}


def mutating_operations(api: Harness) -> list[tuple[str, str, Any]]:
    """Every mutating (method, concrete path, body) in the app's OpenAPI document."""
    out = []
    for template, operations in api.client.get("/openapi.json").json()["paths"].items():
        for method, op in operations.items():
            if method not in MUTATING:
                continue
            path = template.replace("{drone}", "d1")
            for param in op.get("parameters", []):
                if param["in"] == "path" and param["name"] == "command":
                    path = path.replace("{command}", param["schema"]["enum"][0])
            body: Any = None
            if "requestBody" in op:
                body = (
                    [{"drone": "d1", "spec": SQUARE}] if template.endswith("formations") else SQUARE
                )
            out.append((method.upper(), path, body))
    return out


@pytest.fixture
def secured(make_api: Any) -> Any:
    with make_api(token=TOKEN) as api:
        yield api


def test_every_mutating_route_needs_the_token(secured: Harness) -> None:
    operations = mutating_operations(secured)
    assert {m for m, _, _ in operations} == {"PUT", "POST", "DELETE"}
    assert len(operations) >= 5
    for method, path, body in operations:
        for headers in (
            {},
            {"Authorization": "Bearer wrong-token-0123456789"},
            {"Authorization": f"Basic {TOKEN}"},
            {"Authorization": TOKEN},
        ):
            r = secured.client.request(method, path, json=body, headers=headers)
            [(loc, msg, kind)] = problems(r, 401)
            assert (loc, kind) == (("header", "Authorization"), "unauthorized"), (method, path)
            assert r.headers["WWW-Authenticate"] == "Bearer"
            assert "bearer token" in msg
    # nothing was done
    assert secured.live.commands == [] and secured.live.assignments_put == []
    assert secured.client.get("/api/v1/audit").json() == []


def test_the_right_token_is_let_through(secured: Harness) -> None:
    for method, path, body in mutating_operations(secured):
        r = secured.client.request(method, path, json=body, headers=secured.auth())
        assert r.status_code != 401, (method, path, r.text)


def test_reads_need_no_token(secured: Harness) -> None:
    for path in (
        "/api/v1/drones",
        "/api/v1/formations",
        "/api/v1/fleet",
        "/api/v1/audit",
        "/healthz",
        "/metrics",
    ):
        assert secured.client.get(path).status_code == 200, path


def test_the_audit_log_names_the_actor(secured: Harness) -> None:
    headers = {**secured.auth(), "X-Wingman-Actor": "cli:alice"}
    secured.client.put("/api/v1/formations/d1", json=SQUARE, headers=headers)
    [entry] = secured.client.get("/api/v1/audit").json()
    assert entry["actor"] == "cli:alice"
    [(loc, _, _)] = problems(
        secured.client.put(
            "/api/v1/formations/d1",
            json=SQUARE,
            headers={**secured.auth(), "X-Wingman-Actor": "no spaces"},
        ),
        422,
    )
    assert loc == ("header", "X-Wingman-Actor")


def test_without_a_token_loopback_callers_may_change_things(api: Harness) -> None:
    assert api.client.put("/api/v1/formations/d1", json=SQUARE).status_code == 200
