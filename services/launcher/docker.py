"""``wingman compose --docker``: the same graph as a docker compose file.

One image, ``wingman:latest``, built from ``deploy/docker/Dockerfile``; every
service (per-drone ones expanded) runs in it with ``network_mode: host`` (the
drones are UDP peers on the host's networks and Zenoh uses explicit
endpoints) and ``init: true`` (so SIGTERM reaches the Python process). The
fleet file is mounted read-only at ``/etc/wingman/fleet.yaml``, and the runs
directory (``${runs_dir}``) at ``/var/lib/wingman/runs`` where a service writes to it. Healthchecks
become commands: ``curl`` for ``http``, ``wingman health --liveliness`` for
Zenoh tokens; ``depends_on`` conditions and restart policies carry over.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from services.launcher.expand import HealthSpec, Plan

IMAGE = "wingman:latest"
CONTAINER_FLEET = "/etc/wingman/fleet.yaml"
CONTAINER_RUNS = "/var/lib/wingman/runs"
APP_DIR = "/app"
DOCKERFILE = "deploy/docker/Dockerfile"


def source_root() -> Path:
    """The checkout the ``services`` package is in (the image's build context)."""
    return Path(__file__).resolve().parents[2]


def duration(seconds: float) -> str:
    """Docker's duration form: ``5s``, ``500ms``."""
    millis = round(seconds * 1000)
    if millis % 1000 == 0:
        return f"{millis // 1000}s"
    return f"{millis}ms"


def _escape(value: str) -> str:
    # docker compose interpolates $ in every value; ours are already substituted.
    return value.replace("$", "$$")


def healthcheck(spec: HealthSpec, connect: list[str]) -> dict[str, Any]:
    """A docker healthcheck for one of ours."""
    if spec.kind == "http":
        test = ["CMD", "curl", "-fsS", "-o", "/dev/null", "--max-time", f"{spec.timeout:g}"]
        test.append(spec.target)
    elif spec.kind == "liveliness":
        test = ["CMD", "wingman", "health", "--liveliness", *(spec.keys or (spec.target,))]
        for endpoint in connect:
            test += ["--connect", endpoint]
        test += ["--timeout", f"{spec.timeout:g}"]
    else:
        test = list(spec.command)
    check: dict[str, Any] = {
        "test": [_escape(t) for t in test],
        "interval": duration(spec.interval),
        "timeout": duration(spec.timeout + 1.0 if spec.kind == "liveliness" else spec.timeout),
        "retries": spec.retries,
        "start_period": duration(spec.start_period),
    }
    if "start_interval" in spec.explicit:  # needs Docker Engine 25; only when asked for
        check["start_interval"] = duration(spec.start_interval)
    return check


def to_docker(
    plan: Plan,
    *,
    context: str,
    dockerfile: str = DOCKERFILE,
    connect: list[str],
    grace: float = 5.0,
) -> dict[str, Any]:
    """The docker compose document for ``plan``.

    ``plan`` should be expanded with ``${python}`` as ``python``, ``${fleet}``
    as :data:`CONTAINER_FLEET` and ``${runs_dir}`` as :data:`CONTAINER_RUNS`;
    ``context`` is the build context as the output file will see it.
    """
    services: dict[str, Any] = {}
    for spec in plan.services.values():
        env: dict[str, str | None] = {
            "PYTHONUNBUFFERED": "1",
            "WINGMAN_SERVICE": spec.name,
            "WINGMAN_PROJECT": plan.project,
        }
        env.update(spec.environment)
        svc: dict[str, Any] = {
            "image": IMAGE,
            "build": {"context": context, "dockerfile": dockerfile},
            "init": True,
            "network_mode": "host",
            "command": [_escape(a) for a in spec.argv],
            "environment": {k: None if v is None else _escape(v) for k, v in env.items()},
            "restart": spec.restart,
            "stop_grace_period": duration(
                spec.stop_grace_period if spec.stop_grace_period is not None else grace
            ),
        }
        if spec.working_dir:
            wd = spec.working_dir
            svc["working_dir"] = _escape(wd if wd.startswith("/") else f"{APP_DIR}/{wd}")
        if spec.depends_on:
            svc["depends_on"] = {d: {"condition": c} for d, c in spec.depends_on.items()}
        if spec.health is not None:
            svc["healthcheck"] = healthcheck(spec.health, connect)
        volumes = []
        if spec.uses_fleet and plan.fleet:
            volumes.append(f"{_escape(plan.fleet)}:{CONTAINER_FLEET}:ro")
        if spec.uses_runs_dir and plan.runs_dir:
            volumes.append(f"{_escape(plan.runs_dir)}:{CONTAINER_RUNS}")
        if volumes:
            svc["volumes"] = volumes
        services[spec.name] = svc
    return {"name": plan.project, "services": services}


class _Dumper(yaml.SafeDumper):
    """No anchors and aliases: a compose file is read by people."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def dump(document: dict[str, Any], source: Path) -> str:
    """The document as YAML, with a header saying where it came from."""
    header = (
        f"# Written by `wingman compose --docker` from {source.name}; do not edit,\n"
        "# regenerate it. Build and start: docker compose -f THIS_FILE up --build\n"
    )
    body = yaml.dump(document, Dumper=_Dumper, sort_keys=False, default_flow_style=False)
    return header + body


def relative_context(out_file: Path | None) -> str:
    """The build context (the source checkout) relative to where the file is written."""
    base = out_file.resolve().parent if out_file is not None else Path.cwd()
    return os.path.relpath(source_root(), base)
