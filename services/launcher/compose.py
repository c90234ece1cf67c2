"""The compose file: docker compose's format where it can be, ``x-wingman`` for the rest.

Example::

    name: wingman
    x-wingman:
      prefix: wingman               # Zenoh key prefix, ${prefix}
      fleet: config/fleet.yaml      # fleet file, ${fleet} (relative to this file)
      api_url: http://127.0.0.1:8000
      restart: {max_restarts: 5, window: 60s, backoff: 0.5s, backoff_max: 8s, reset_after: 10s}
    services:
      router:
        command: wingman router --config ${fleet}
        restart: on-failure
        healthcheck: {liveliness: router/*}
      gateway-${drone}:
        x-wingman: {per_drone: true}
        command: [wingman, gateway, --config, "${fleet}", --drone, "${drone}"]
        environment: {WINGMAN_DRONE: "${drone}"}
        depends_on:
          router: {condition: service_healthy}
        restart: on-failure
        healthcheck: {liveliness: "gateway/${drone}", interval: 2s, start_period: 5s}
      sim:
        profiles: [sim]
        command: wingman sim --config ${fleet}
        depends_on: [router]

:func:`load_compose` parses and checks everything that does not depend on the
fleet: key names and types, restart values, dependency targets and cycles,
healthchecks that a ``service_healthy`` needs, and the ``$`` forms. Every
problem is reported at once as one :class:`ConfigError` with its line.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, Self

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import ErrorDetails

from services.launcher import interpolate
from shared.config_file import (
    LineMap,
    Problem,
    dotted,
    parse_yaml,
    pydantic_message,
    read_text,
    validation_problems,
)
from shared.duration import parse_duration
from shared.errors import ConfigError

Condition = Literal["service_started", "service_healthy"]
RestartPolicy = Literal["no", "on-failure", "always"]

DRONE = "${drone}"
_SERVICE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*\Z")


def _command(value: object) -> object:
    if isinstance(value, str):
        if not value.strip():
            raise ValueError("command is empty")
        return value
    if isinstance(value, list):
        if not value:
            raise ValueError("command is an empty list")
        if not all(isinstance(v, str | int | float) and not isinstance(v, bool) for v in value):
            raise ValueError("every item of a command list must be a string")
        return [str(v) for v in value]
    raise ValueError("command must be a string or a list of strings")


def _scalar(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str | int | float):
        return str(value)
    raise ValueError("an environment value must be a string, number or boolean")


def _environment(value: object) -> object:
    if value is None:
        return {}
    if isinstance(value, dict):
        return {str(k): None if v is None else _scalar(v) for k, v in value.items()}
    if isinstance(value, list):
        env: dict[str, str | None] = {}
        for item in value:
            if not isinstance(item, str) or not item or item.startswith("="):
                raise ValueError("each environment list item must be 'KEY=VALUE' or 'KEY'")
            key, sep, val = item.partition("=")
            env[key] = val if sep else None
        return env
    raise ValueError("environment must be a map or a list of 'KEY=VALUE'")


def _restart(value: object) -> object:
    # YAML 1.1 reads an unquoted `no` as false; docker compose wants "no".
    return "no" if value is False else value


def _test(value: object) -> object:
    if isinstance(value, str):
        return ["CMD-SHELL", value]
    return value


Duration = Annotated[float, BeforeValidator(parse_duration)]
Command = Annotated[str | list[str], BeforeValidator(_command)]
Environment = Annotated[dict[str, str | None], BeforeValidator(_environment)]


class Model(BaseModel):
    """Base: unknown keys are errors, except docker's ``x-`` extension keys."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True, frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _drop_extensions(cls, data: Any) -> Any:
        if isinstance(data, dict):
            return {
                k: v
                for k, v in data.items()
                if not (isinstance(k, str) and k.startswith("x-") and k != "x-wingman")
            }
        return data


class RestartLimits(Model):
    """When to back off and when to give up on a crashing service."""

    max_restarts: int = Field(5, ge=0, description="give up after more crashes than this ...")
    window: Duration = Field(60.0, description="... within this many seconds")
    backoff: Duration = Field(0.5, gt=0, description="first restart delay, doubled each crash")
    backoff_max: Duration = Field(8.0, gt=0, description="longest restart delay")
    reset_after: Duration = Field(10.0, description="up this long resets the delay")


class Healthcheck(Model):
    """Docker's healthcheck plus two probes of ours: ``liveliness`` and ``http``."""

    test: Annotated[list[str] | None, BeforeValidator(_test)] = None
    liveliness: str | None = Field(
        None, description="Zenoh liveliness token under {prefix}/alive/, e.g. gateway/${drone}"
    )
    http: str | None = Field(None, description="a URL that answers 2xx when healthy")
    interval: Duration = 2.0
    timeout: Duration = 2.0
    retries: int = Field(3, ge=1)
    start_period: Duration = 0.0
    start_interval: Duration = 0.25
    disable: bool = False

    @field_validator("test")
    @classmethod
    def _test_form(cls, value: list[str] | None) -> list[str] | None:
        if value is None:
            return None
        if not value or value[0] not in ("CMD", "CMD-SHELL", "NONE"):
            raise ValueError("test must start with CMD, CMD-SHELL or NONE (or be a string)")
        if value[0] != "NONE" and len(value) < 2:
            raise ValueError(f"test {value[0]} needs a command")
        return value

    @field_validator("http")
    @classmethod
    def _http_form(cls, value: str | None) -> str | None:
        if value is not None and not value.startswith(("http://", "https://", "${")):
            raise ValueError("http must be an http:// or https:// URL")
        return value

    @field_validator("liveliness")
    @classmethod
    def _key_form(cls, value: str | None) -> str | None:
        if value is not None and (
            not value.strip("/") or value != value.strip("/") or any(c.isspace() for c in value)
        ):
            raise ValueError("liveliness must be a key such as gateway/${drone}")
        return value

    @model_validator(mode="after")
    def _one_probe(self) -> Self:
        probes = [p for p in (self.test, self.liveliness, self.http) if p is not None]
        if self.disabled:
            return self
        if len(probes) != 1:
            raise ValueError("a healthcheck needs exactly one of test, liveliness or http")
        return self

    @property
    def disabled(self) -> bool:
        """``disable: true`` or ``test: [NONE]``."""
        return self.disable or (self.test is not None and self.test[0] == "NONE")


class DependsOn(Model):
    """The long form of one ``depends_on`` entry."""

    condition: Condition = "service_started"


class ServiceExtension(Model):
    """A service's ``x-wingman``."""

    per_drone: bool = False
    restart: RestartLimits | None = None


class Service(Model):
    """One entry of ``services``."""

    command: Command
    environment: Environment = Field(default_factory=dict)
    depends_on: dict[str, DependsOn] = Field(default_factory=dict)
    restart: Annotated[RestartPolicy, BeforeValidator(_restart)] = "no"
    healthcheck: Healthcheck | None = None
    profiles: list[str] = Field(default_factory=list)
    working_dir: str | None = None
    stop_grace_period: Duration | None = None
    x_wingman: ServiceExtension = Field(default_factory=ServiceExtension, alias="x-wingman")

    @field_validator("depends_on", mode="before")
    @classmethod
    def _depends_on(cls, value: object) -> object:
        if value is None:
            return {}
        if isinstance(value, list):
            if not all(isinstance(v, str) for v in value):
                raise ValueError("each depends_on list item must be a service name")
            return {v: {} for v in value}
        if isinstance(value, dict):
            return {k: {} if v is None else v for k, v in value.items()}
        raise ValueError("depends_on must be a list of services or a map of service: {condition}")

    @property
    def health(self) -> Healthcheck | None:
        """The healthcheck, unless there is none or it is disabled."""
        hc = self.healthcheck
        return None if hc is None or hc.disabled else hc


class ProjectExtension(Model):
    """The top-level ``x-wingman``."""

    prefix: str | None = Field(None, description="Zenoh key prefix (default wingman)")
    fleet: str | None = Field(None, description="fleet file, relative to the compose file")
    api_url: str | None = Field(None, description="the REST API, asked to land before a stop")
    restart: RestartLimits = Field(default_factory=RestartLimits)
    drones_per_process: Annotated[int, Field(ge=1)] | Literal["auto"] = Field(
        "auto",
        description="how many drones one process of a per-drone service holds: 'auto' is one "
        "each for a small fleet and about one process per core for a large one",
    )


class ComposeModel(Model):
    """The whole file."""

    name: str | None = None
    version: str | None = Field(None, description="obsolete in docker compose; ignored")
    services: dict[str, Service] = Field(min_length=1)
    x_wingman: ProjectExtension = Field(default_factory=ProjectExtension, alias="x-wingman")


class ComposeFile:
    """A checked compose file: the model, where it came from, and its lines."""

    def __init__(self, path: Path, model: ComposeModel, lines: LineMap) -> None:
        self.path = path
        self.model = model
        self.lines = lines

    @property
    def directory(self) -> Path:
        """The directory relative paths are taken from."""
        return self.path.parent

    def line(self, *path: str | int) -> int | None:
        """The line of a path such as ``("services", "api", "restart")``."""
        return self.lines.line(path)

    def problem(self, path: tuple[str | int, ...], message: str) -> Problem:
        """A problem located at ``path``."""
        return Problem(dotted(path), self.line(*path), message)

    def error(self, problems: list[Problem]) -> ConfigError:
        """One ConfigError for ``problems``."""
        return ConfigError(str(self.path), problems)

    def dependency_path(self, service: str, target: str) -> tuple[str | int, ...]:
        """The path of ``service``'s ``depends_on`` entry for ``target`` (either form)."""
        base = ("services", service, "depends_on")
        if (*base, target) in self.lines.lines:
            return (*base, target)
        index = 0
        while (*base, index) in self.lines.lines:
            if self._raw_dep(service, index) == target:
                return (*base, index)
            index += 1
        return base

    def _raw_dep(self, service: str, index: int) -> str | None:
        deps = list(self.model.services[service].depends_on)
        return deps[index] if index < len(deps) else None


def _friendly(err: ErrorDetails) -> str:
    kind = err["type"]
    loc = err["loc"]
    if kind == "extra_forbidden":
        return f"unknown key '{loc[-1]}'"
    if kind == "missing":
        return f"missing required key '{loc[-1]}'"
    return pydantic_message(err)


def _hint_quoting(problem: tuple[str, int | None, str], text: str) -> Problem:
    """A YAML error on a line with ``${`` is most likely an unquoted one in a flow."""
    where, line, message = problem
    text_lines = text.splitlines()
    if line is not None and 0 < line <= len(text_lines) and "${" in text_lines[line - 1]:
        message += " (inside [ ] or { }, quote a value that contains ${...})"
    return Problem(where, line, message)


def load_compose(path: str | Path, environ: Mapping[str, str] | None = None) -> ComposeFile:
    """Read and check a compose file; raises ConfigError naming each problem's line."""
    path = Path(path)
    environ = os.environ if environ is None else environ
    text = read_text(path)
    try:
        data, lines, problems = parse_yaml(text, str(path))
    except ConfigError as exc:
        raise ConfigError(str(path), [_hint_quoting(p, text) for p in exc.problems]) from None
    if not isinstance(data, dict):
        problems.append(Problem("<root>", 1, "the file must be a mapping with 'services:'"))
        raise ConfigError(str(path), problems)
    try:
        model = ComposeModel.model_validate(data)
    except ValidationError as exc:
        problems.extend(validation_problems(exc, lines, _friendly))
        raise ConfigError(str(path), problems) from None
    compose = ComposeFile(path, model, lines)
    problems.extend(_check_names(compose))
    problems.extend(_check_substitutions(compose, environ))
    problems.extend(_check_dependencies(compose))
    if problems:
        raise compose.error(problems)
    return compose


def _check_names(compose: ComposeFile) -> list[Problem]:
    problems: list[Problem] = []
    for name, service in compose.model.services.items():
        where = ("services", name)
        per_drone = service.x_wingman.per_drone
        if per_drone and DRONE not in name:
            problems.append(
                compose.problem(where, f"per-drone service '{name}' needs '{DRONE}' in its name")
            )
        if not per_drone and "$" in name:
            problems.append(
                compose.problem(where, f"only per-drone services may use {DRONE} in a name")
            )
        if not _SERVICE_NAME.match(name.replace(DRONE, "d")):
            problems.append(
                compose.problem(
                    where, f"'{name}' is not a service name (letters, digits, '_', '.', '-')"
                )
            )
    return problems


def strings_of(service: Service) -> list[tuple[tuple[str | int, ...], str]]:
    """Every string of a service that ``$`` forms are substituted in, with its path."""
    out: list[tuple[tuple[str | int, ...], str]] = []
    if isinstance(service.command, str):
        out.append((("command",), service.command))
    else:
        out.extend((("command", i), arg) for i, arg in enumerate(service.command))
    out.extend((("environment", k), v) for k, v in service.environment.items() if v is not None)
    if service.working_dir is not None:
        out.append((("working_dir",), service.working_dir))
    hc = service.healthcheck
    if hc is not None:
        if hc.liveliness is not None:
            out.append((("healthcheck", "liveliness"), hc.liveliness))
        if hc.http is not None:
            out.append((("healthcheck", "http"), hc.http))
        if hc.test is not None:
            out.extend((("healthcheck", "test", i), arg) for i, arg in enumerate(hc.test))
    return out


def _check_substitutions(compose: ComposeFile, environ: Mapping[str, str]) -> list[Problem]:
    problems: list[Problem] = []
    for name, service in compose.model.services.items():
        allowed = {"api_url", "fleet", "prefix", "python", "runs_dir"}
        if service.x_wingman.per_drone:
            allowed.add("drone")
        for sub, text in strings_of(service):
            try:
                interpolate.check(text, allowed, environ)
            except interpolate.InterpolationError as exc:
                problems.append(compose.problem(("services", name, *sub), str(exc)))
    return problems


def _check_dependencies(compose: ComposeFile) -> list[Problem]:
    services = compose.model.services
    problems: list[Problem] = []
    for name, service in services.items():
        for target, dep in service.depends_on.items():
            where = compose.dependency_path(name, target)
            if target not in services:
                known = ", ".join(sorted(services))
                problems.append(
                    compose.problem(
                        where, f"'{name}' depends on '{target}', which is not a service ({known})"
                    )
                )
                continue
            if dep.condition == "service_healthy" and services[target].health is None:
                problems.append(
                    compose.problem(
                        where,
                        f"'{name}' waits for '{target}' to be healthy, "
                        f"but '{target}' has no healthcheck",
                    )
                )
    cycle = find_cycle({n: [t for t in s.depends_on if t in services] for n, s in services.items()})
    if cycle is not None:
        where = compose.dependency_path(cycle[0], cycle[1])
        problems.append(compose.problem(where, "dependency cycle: " + " -> ".join(cycle)))
    return problems


def find_cycle(graph: Mapping[str, list[str]]) -> list[str] | None:
    """A cycle ``[a, b, ..., a]`` in ``graph`` (node -> what it depends on), or None."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in graph.get(node, []):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state:
                found = visit(nxt)
                if found is not None:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in graph:
        if node not in state:
            found = visit(node)
            if found is not None:
                return found
    return None


def normalize_project_name(name: str) -> str:
    """Docker compose's rule: lower case letters, digits, '-' and '_', starting alphanumeric."""
    cleaned = re.sub(r"[^a-z0-9_-]", "", name.lower()).lstrip("_-")
    return cleaned or "default"


def project_name(compose_path: Path, declared: str | None, override: str | None = None) -> str:
    """``-p NAME``, else the file's ``name:``, else the compose file's directory name."""
    for candidate in (override, declared):
        if candidate:
            return normalize_project_name(candidate)
    return normalize_project_name(compose_path.resolve().parent.name)
