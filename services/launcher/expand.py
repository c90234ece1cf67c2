"""From a checked compose file and a list of drone ids to the graph to run.

Profiles pick the services (a service with no ``profiles`` is always on); each
per-drone service becomes one service per group of drones (:func:`drone_groups`:
one drone each for a small fleet, about one group per core for a large one);
every ``$`` form is substituted (``${drone}`` is the group's ids joined by
commas, and a group of several is named by its index: ``controller-g1``);
dependencies resolve to expanded names: a per-drone service that depends on a
per-drone one depends on the groups that hold the same drones, any other
service that depends on a per-drone one depends on all of them. A dependency
on a service that its profile leaves out is dropped (and listed in
:attr:`Plan.dropped`).
"""

from __future__ import annotations

import math
import os
import re
import shlex
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from services.launcher import interpolate
from services.launcher.compose import (
    DRONE,
    ComposeFile,
    Condition,
    RestartLimits,
    RestartPolicy,
    Service,
    strings_of,
)
from shared.config_file import Problem
from shared.errors import ConfigError
from shared.keys import DEFAULT_PREFIX, Keys

_DRONE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*\Z")
_SHELL_PUNCTUATION = set("();<>|&")

ProbeKind = Literal["http", "liveliness", "command"]


@dataclass(frozen=True)
class HealthSpec:
    """One service's health probe, with every ``$`` form substituted."""

    kind: ProbeKind
    target: str  # the URL, the full liveliness key(s, space-separated), or the shell command
    command: tuple[str, ...] = ()  # for kind "command": docker's ["CMD", ...] or ["CMD-SHELL", s]
    interval: float = 2.0
    timeout: float = 2.0
    retries: int = 3
    start_period: float = 0.0
    start_interval: float = 0.25
    explicit: frozenset[str] = frozenset()  # the fields the file sets (for the docker export)
    keys: tuple[str, ...] = ()  # for kind "liveliness": every key that must be alive


@dataclass(frozen=True)
class ServiceSpec:
    """One process to run."""

    name: str
    template: str  # its key in the compose file (``gateway-${drone}``)
    drones: tuple[str, ...]  # the drones a per-drone service's process holds; () for others
    argv: tuple[str, ...]
    shell: bool  # argv is ("/bin/sh", "-c", command)
    environment: Mapping[str, str | None]
    working_dir: str | None
    depends_on: Mapping[str, Condition]
    restart: RestartPolicy
    health: HealthSpec | None
    limits: RestartLimits
    stop_grace_period: float | None
    uses_fleet: bool
    line: int | None
    uses_runs_dir: bool = False  # its command or environment names ${runs_dir}


@dataclass
class Plan:
    """The expanded graph, services in a valid start order."""

    project: str
    compose_path: Path
    project_dir: Path
    prefix: str
    api_url: str
    fleet: str | None
    drones: tuple[str, ...]
    services: dict[str, ServiceSpec]
    dropped: list[tuple[str, str]] = field(default_factory=list)  # (service, dependency)
    runs_dir: str | None = None  # ${runs_dir}: where recordings go, absolute

    @property
    def records_to(self) -> str | None:
        """Where the graph's recordings go: ``runs_dir`` if a service writes there."""
        if self.runs_dir and any(s.uses_runs_dir for s in self.services.values()):
            return self.runs_dir
        return None

    def dependents(self, name: str) -> list[str]:
        """Services that depend on ``name``."""
        return [s.name for s in self.services.values() if name in s.depends_on]

    def select(self, names: Sequence[str]) -> Plan:
        """Only ``names`` and what they depend on (``wingman up api``)."""
        unknown = [n for n in names if n not in self.services]
        if unknown:
            known = ", ".join(self.services)
            raise ConfigError(
                str(self.compose_path),
                [("(command line)", None, f"no service '{n}' (known: {known})") for n in unknown],
            )
        keep: set[str] = set()
        todo = list(names)
        while todo:
            name = todo.pop()
            if name not in keep:
                keep.add(name)
                todo.extend(self.services[name].depends_on)
        services = {n: s for n, s in self.services.items() if n in keep}
        return Plan(
            self.project,
            self.compose_path,
            self.project_dir,
            self.prefix,
            self.api_url,
            self.fleet,
            self.drones,
            services,
            [d for d in self.dropped if d[0] in keep],
            self.runs_dir,
        )


def active_profiles(*, sim: bool, record: bool, extra: Collection[str] = ()) -> set[str]:
    """``sim`` under ``--sim``, else ``real``; ``record`` unless ``--no-record``; plus ``extra``."""
    profiles = set(extra)
    profiles.add("sim" if sim else "real")
    if record:
        profiles.add("record")
    return profiles


def enabled(service: Service, profiles: Collection[str]) -> bool:
    """Docker's rule: no profiles means always; else any one of them active."""
    return not service.profiles or any(p in profiles for p in service.profiles)


def needs_drones(compose: ComposeFile, profiles: Collection[str]) -> bool:
    """Whether any enabled service is per-drone (so the fleet must be read)."""
    return any(
        s.x_wingman.per_drone and enabled(s, profiles) for s in compose.model.services.values()
    )


#: Up to this many drones, ``auto`` runs one process per drone and per-drone service.
AUTO_ONE_EACH = 4

DronesPerProcess = int | Literal["auto"]


def drone_groups(
    drones: Sequence[str], per_process: DronesPerProcess, cores: int | None = None
) -> list[tuple[str, ...]]:
    """The drones of each process of a per-drone service, in order.

    ``auto``: one drone per process up to :data:`AUTO_ONE_EACH` drones, else one
    process per core (``cores``, default this machine's), the drones spread
    evenly. An integer: that many drones per process (the last holds the rest).
    """
    if per_process == "auto":
        if len(drones) <= AUTO_ONE_EACH:
            size = 1
        else:
            processes = max(1, cores if cores is not None else os.cpu_count() or 1)
            size = math.ceil(len(drones) / processes)
    else:
        size = per_process
    if size <= 1:
        return [(d,) for d in drones]
    # spread evenly: sizes differ by at most one
    count = math.ceil(len(drones) / size)
    base, extra = divmod(len(drones), count)
    groups, start = [], 0
    for i in range(count):
        end = start + base + (1 if i < extra else 0)
        groups.append(tuple(drones[start:end]))
        start = end
    return groups


def group_name(template: str, group: Sequence[str], index: int) -> str:
    """``controller-${drone}`` for one drone: ``controller-d1``; for several: ``controller-g1``."""
    label = group[0] if len(group) == 1 else f"g{index + 1}"
    return template.replace(DRONE, label)


def split_command(raw: str) -> tuple[list[str], bool]:
    """A string command's argv, and whether it needs ``/bin/sh -c`` (``|``, ``;``, ``&&``...)."""
    lexer = shlex.shlex(interpolate.strip(raw), posix=True, punctuation_chars=True)
    lexer.whitespace_split = False
    try:
        tokens = list(lexer)
    except ValueError:
        tokens = []
    if any(tok and set(tok) <= _SHELL_PUNCTUATION for tok in tokens):
        return [raw], True
    return shlex.split(raw), False


def expand(
    compose: ComposeFile,
    *,
    drones: Sequence[str],
    profiles: Collection[str],
    variables: Mapping[str, str],
    environ: Mapping[str, str],
    project: str,
    project_dir: Path | None = None,
    api_url: str = "http://127.0.0.1:8000",
    drones_source: str | None = None,
    drones_per_process: DronesPerProcess | None = None,
) -> Plan:
    """Expand ``compose`` for ``drones``; raises ConfigError for what only now shows.

    ``variables`` holds ``prefix`` and ``python`` (and ``fleet`` if there is a
    fleet file); ``drones_source`` names where the ids came from, for errors;
    ``drones_per_process`` overrides the file's ``x-wingman.drones_per_process``.
    """
    problems: list[Problem] = []
    source = drones_source or "(drones)"
    for index, ident in enumerate(drones):
        if not _DRONE_ID.match(ident):
            raise ConfigError(
                source, [(f"drones[{index}]", None, f"'{ident}' is not a usable drone id")]
            )
    if len(set(drones)) != len(drones):
        raise ConfigError(source, [("drones", None, "a drone id is given twice")])

    model = compose.model
    templates = {n: s for n, s in model.services.items() if enabled(s, profiles)}
    per_drone = {n for n, s in templates.items() if s.x_wingman.per_drone}
    dropped: list[tuple[str, str]] = []
    specs: dict[str, ServiceSpec] = {}
    origin: dict[str, str] = {}
    groups = drone_groups(drones, drones_per_process or model.x_wingman.drones_per_process)

    for template, service in templates.items():
        instances: list[tuple[str, ...]] = groups if template in per_drone else [()]
        for index, group in enumerate(instances):
            name = group_name(template, group, index) if group else template
            if name in specs:
                problems.append(
                    compose.problem(
                        ("services", template),
                        f"expands to '{name}', which '{origin[name]}' is already",
                    )
                )
                continue
            values = dict(variables)
            if group:
                values["drone"] = ",".join(group)
            try:
                spec = _expand_one(
                    compose, template, service, name, group, values, environ, templates, groups
                )
            except _LocatedError as exc:
                problems.append(compose.problem(("services", template, *exc.path), exc.message))
                continue
            for target in service.depends_on:
                if target not in templates:
                    dropped.append((name, target))
            specs[name] = spec
            origin[name] = template
    if problems:
        raise compose.error(problems)

    return Plan(
        project=project,
        compose_path=compose.path,
        project_dir=project_dir or compose.directory,
        prefix=variables.get("prefix", "wingman"),
        api_url=api_url,
        fleet=variables.get("fleet"),
        drones=tuple(drones),
        services=_ordered(specs),
        dropped=dropped,
        runs_dir=variables.get("runs_dir"),
    )


class _LocatedError(Exception):
    def __init__(self, path: tuple[str | int, ...], message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(message)


def _sub(
    text: str, path: tuple[str | int, ...], values: Mapping[str, str], environ: Mapping[str, str]
) -> str:
    try:
        return interpolate.substitute(text, values, environ)
    except interpolate.InterpolationError as exc:
        raise _LocatedError(path, str(exc)) from exc


def _expand_one(
    compose: ComposeFile,
    template: str,
    service: Service,
    name: str,
    group: tuple[str, ...],
    values: Mapping[str, str],
    environ: Mapping[str, str],
    templates: Mapping[str, Service],
    groups: Sequence[tuple[str, ...]],
) -> ServiceSpec:
    if isinstance(service.command, str):
        tokens, shell = split_command(service.command)
        if shell:
            argv = ["/bin/sh", "-c", _sub(service.command, ("command",), values, environ)]
        else:
            argv = [_sub(t, ("command",), values, environ) for t in tokens]
            if not argv:
                raise _LocatedError(("command",), "command is empty")
    else:
        shell = False
        argv = [_sub(a, ("command", i), values, environ) for i, a in enumerate(service.command)]
    env = {
        k: None if v is None else _sub(v, ("environment", k), values, environ)
        for k, v in service.environment.items()
    }
    working_dir = (
        _sub(service.working_dir, ("working_dir",), values, environ)
        if service.working_dir is not None
        else None
    )
    depends: dict[str, Condition] = {}
    for target, dep in service.depends_on.items():
        if target not in templates:
            continue
        if templates[target].x_wingman.per_drone:
            for index, other in enumerate(groups):
                if not group or set(other) & set(group):
                    depends[group_name(target, other, index)] = dep.condition
        else:
            depends[target] = dep.condition
    limits = compose.model.x_wingman.restart
    if service.x_wingman.restart is not None:
        limits = limits.model_copy(update=service.x_wingman.restart.model_dump(exclude_unset=True))
    uses_fleet = any(interpolate.uses(text, "fleet") for _, text in strings_of(service))
    uses_runs_dir = any(interpolate.uses(text, "runs_dir") for _, text in strings_of(service))
    return ServiceSpec(
        name=name,
        template=template,
        drones=group,
        argv=tuple(argv),
        shell=shell,
        environment=env,
        working_dir=working_dir,
        depends_on=depends,
        restart=service.restart,
        health=_health(service, values, environ, group),
        limits=limits,
        stop_grace_period=service.stop_grace_period,
        uses_fleet=uses_fleet,
        line=compose.line("services", template),
        uses_runs_dir=uses_runs_dir,
    )


def _health(
    service: Service,
    values: Mapping[str, str],
    environ: Mapping[str, str],
    group: tuple[str, ...] = (),
) -> HealthSpec | None:
    hc = service.health
    if hc is None:
        return None
    timing = {
        "interval": hc.interval,
        "timeout": hc.timeout,
        "retries": hc.retries,
        "start_period": hc.start_period,
        "start_interval": hc.start_interval,
        "explicit": frozenset(hc.model_fields_set),
    }
    if hc.http is not None:
        url = _sub(hc.http, ("healthcheck", "http"), values, environ)
        return HealthSpec("http", url, **timing)  # type: ignore[arg-type]  # the compose model's types
    if hc.liveliness is not None:
        # A process that holds several drones is healthy once every drone's token is.
        keys = Keys(values.get("prefix", DEFAULT_PREFIX))
        alive = tuple(
            keys.alive_under(
                _sub(hc.liveliness, ("healthcheck", "liveliness"), {**values, "drone": d}, environ)
            )
            for d in (group or (values.get("drone", ""),))
        )
        return HealthSpec("liveliness", " ".join(alive), keys=alive, **timing)  # type: ignore[arg-type]  # the compose model's types
    assert hc.test is not None
    test = tuple(
        _sub(a, ("healthcheck", "test", i), values, environ) for i, a in enumerate(hc.test)
    )
    shown = test[1] if test[0] == "CMD-SHELL" else shlex.join(test[1:])
    return HealthSpec("command", shown, command=test, **timing)  # type: ignore[arg-type]  # the compose model's types


def _ordered(specs: Mapping[str, ServiceSpec]) -> dict[str, ServiceSpec]:
    """Services in dependency order, keeping file order among equals."""
    done: dict[str, ServiceSpec] = {}
    pending = dict(specs)
    while pending:
        ready = [n for n, s in pending.items() if all(d in done for d in s.depends_on)]
        if not ready:  # the file's own cycle check makes this unreachable
            raise ConfigError("(graph)", [("services", None, "dependency cycle")])
        for name in ready:
            done[name] = pending.pop(name)
    return done
