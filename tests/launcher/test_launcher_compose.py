"""The compose file: what it accepts, and the line of everything it rejects."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from services.launcher.compose import load_compose, project_name
from services.launcher.interpolate import InterpolationError, substitute
from shared.errors import ConfigError


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "wingman.compose.yaml"
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return path


def problems(tmp_path: Path, text: str) -> list[tuple[str, int | None, str]]:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_compose(path)
    assert info.value.path == str(path)
    assert str(path) in str(info.value)
    return info.value.problems


def test_accepts_the_docker_forms(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        """
        name: Demo
        version: "3.9"
        x-anchors: {ignored: true}
        services:
          router:
            command: wingman router
            restart: no
            healthcheck: {liveliness: router, interval: 1m30s, timeout: 500ms, retries: 2}
            x-notes: ignored too
          api:
            command: [wingman, api, --port, 8000]
            environment: [A=1, B]
            depends_on: [router]
            restart: always
            healthcheck: {http: "http://127.0.0.1:8000/healthz"}
            stop_grace_period: 2s
          probe:
            command: sleep 1
            environment: {X: 1, Y: true, Z: null}
            depends_on:
              router: {condition: service_healthy}
              api:
            restart: on-failure
            healthcheck: {test: "exit 0"}
        """,
    )
    compose = load_compose(path)
    services = compose.model.services
    assert services["router"].restart == "no"  # YAML's bare `no` is false; docker means "no"
    hc = services["router"].healthcheck
    assert hc is not None and hc.interval == 90.0 and hc.timeout == 0.5 and hc.retries == 2
    assert services["api"].command == ["wingman", "api", "--port", "8000"]
    assert services["api"].environment == {"A": "1", "B": None}
    assert services["api"].stop_grace_period == 2.0
    assert services["probe"].environment == {"X": "1", "Y": "true", "Z": None}
    deps = services["probe"].depends_on
    assert deps["router"].condition == "service_healthy"
    assert deps["api"].condition == "service_started"
    assert services["probe"].healthcheck is not None
    assert services["probe"].healthcheck.test == ["CMD-SHELL", "exit 0"]
    assert project_name(path, compose.model.name) == "demo"


@pytest.mark.parametrize(
    ("text", "line", "fragment"),
    [
        (
            """
            services:
              a:
                command: [one, two
              b: {}
            """,
            4,
            "a flow sequence (from line 3): expected ',' or ']'",
        ),
        (
            """
            services:
              a:
                command: run
                comand: typo
            """,
            4,
            "unknown key 'comand'",
        ),
        (
            """
            services:
              a:
                command: run
              b:
                command: run
                depends_on: [a, nope]
            """,
            6,
            "'b' depends on 'nope', which is not a service",
        ),
        (
            """
            services:
              a:
                command: run
                depends_on: [c]
              b:
                command: run
                depends_on: [a]
              c:
                command: run
                depends_on:
                  b: {condition: service_started}
            """,
            4,
            "dependency cycle: a -> c -> b -> a",
        ),
        (
            """
            services:
              a:
                command: run
                restart: sometimes
            """,
            4,
            "'no', 'on-failure' or 'always'",
        ),
        (
            """
            services:
              a:
                command: run
              b:
                environment: {X: 1}
            """,
            4,
            "missing required key 'command'",
        ),
        (
            """
            services:
              a:
                command: run
              b:
                command: run
                depends_on:
                  a: {condition: service_healthy}
            """,
            7,
            "'a' has no healthcheck",
        ),
        (
            """
            services:
              a:
                command: run
                healthcheck: {interval: 2s}
            """,
            4,
            "exactly one of test, liveliness or http",
        ),
        (
            """
            services:
              a:
                command: run
                healthcheck: {http: "http://x", interval: soon}
            """,
            4,
            "'soon' is not a duration",
        ),
        (
            """
            services:
              a:
                command: echo ${drone}
            """,
            3,
            "only allowed in a per-drone service",
        ),
        (
            """
            services:
              gateway:
                x-wingman: {per_drone: true}
                command: run
            """,
            2,
            "needs '${drone}' in its name",
        ),
        (
            """
            services:
              a:
                command: echo $1
            """,
            3,
            "write '$$' for a literal '$'",
        ),
        (
            """
            services:
              a:
                command: run
              a:
                command: again
            """,
            4,
            "key 'a' is given twice",
        ),
        (
            """
            services:
              a:
                command: [run, "${drone"]
            """,
            3,
            "invalid substitution",
        ),
        (
            """
            services:
              a:
                command: run
            networks: {}
            """,
            4,
            "unknown key 'networks'",
        ),
    ],
    ids=[
        "yaml",
        "unknown-key",
        "unknown-target",
        "cycle",
        "restart",
        "no-command",
        "healthy-without-check",
        "healthcheck-without-probe",
        "duration",
        "drone-outside-per-drone",
        "per-drone-name",
        "lone-dollar",
        "duplicate-key",
        "bad-substitution",
        "unsupported-docker-key",
    ],
)
def test_rejects_with_line(tmp_path: Path, text: str, line: int, fragment: str) -> None:
    found = problems(tmp_path, text)
    assert any(ln == line and fragment in msg for _, ln, msg in found), found


def test_reports_every_problem_at_once(tmp_path: Path) -> None:
    found = problems(
        tmp_path,
        """
        services:
          a:
            command: run
            depends_on: [ghost]
          b:
            command: run
            depends_on: [spirit]
        """,
    )
    assert [(ln, "ghost" in msg or "spirit" in msg) for _, ln, msg in found] == [
        (4, True),
        (7, True),
    ]


def test_yaml_error_hints_at_quoting_substitutions(tmp_path: Path) -> None:
    found = problems(
        tmp_path,
        """
        services:
          gw-${drone}:
            x-wingman: {per_drone: true}
            command: run
          ctl:
            command: run
            depends_on: [gw-${drone}]
        """,
    )
    assert found[0][1] == 7 and "quote a value" in found[0][2]


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_compose(tmp_path / "absent.yaml")


def test_unset_environment_variable_is_an_error(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        """
        services:
          a:
            command: run ${WINGMAN_TEST_SURELY_UNSET} ${WINGMAN_TEST_ALSO_UNSET:-fine}
        """,
    )
    with pytest.raises(ConfigError, match="WINGMAN_TEST_SURELY_UNSET' is not set"):
        load_compose(path, environ={})


def test_substitution_forms() -> None:
    env = {"HOME": "/home/pilot", "EMPTY": ""}
    values = {"drone": "d1", "prefix": "lab"}
    assert substitute("${drone}/$prefix", values, env) == "d1/lab"
    assert substitute("$$HOME ${HOME}", values, env) == "$HOME /home/pilot"
    assert substitute("${EMPTY:-x} ${EMPTY-x} ${UNSET-y}", values, env) == "x  y"
    with pytest.raises(InterpolationError, match="need it"):
        substitute("${UNSET:?need it}", values, env)
    with pytest.raises(InterpolationError, match="'fleet' is not set"):
        substitute("${fleet}", values, env)


def test_the_shipped_compose_file_is_valid() -> None:
    root = Path(__file__).resolve().parents[2]
    compose = load_compose(root / "deploy" / "compose.yaml")
    assert "router" in compose.model.services
    assert compose.model.services["gateway-${drone}"].x_wingman.per_drone
