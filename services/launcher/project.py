"""From command-line options to a :class:`Plan`: which file, which drones, which profiles.

Shared by ``wingman up`` and ``wingman compose``; ``ps``, ``down`` and
``logs`` use :func:`find_project` to find the run state of the same project.

Precedence, highest first:

* compose file: ``-f``, ``$WINGMAN_COMPOSE_FILE``, ``./deploy/compose.yaml``, then the
  checkout's own ``deploy/compose.yaml``;
* project name: ``-p``, the file's ``name:``, the file's directory name;
* fleet file (``${fleet}``): ``--fleet``, ``$WINGMAN_FLEET``, ``x-wingman.fleet``
  (relative to the compose file), ``config/fleet.yaml`` in the project directory;
* drone ids: ``--drones d1,d2``, else the fleet file's drones (read only when an
  enabled service is per-drone);
* prefix (``${prefix}``): ``--prefix``, ``$WINGMAN_PREFIX``, ``x-wingman.prefix``, ``wingman``;
* recordings (``${runs_dir}``): ``--runs-dir``, else ``./runs`` of the directory the
  command runs in (not the project's), as an absolute path.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
from collections.abc import Mapping
from pathlib import Path

from services.launcher.compose import ComposeFile, load_compose, project_name
from services.launcher.errors import LauncherError
from services.launcher.expand import Plan, active_profiles, expand, needs_drones
from services.launcher.state import RunDir, projects, state_root
from shared.config_file import Problem
from shared.errors import ConfigError

DEFAULT_COMPOSE_FILES = ("deploy/compose.yaml",)
#: The checkout's own graph, used when the working directory has none.
CHECKOUT_COMPOSE_FILE = Path(__file__).resolve().parents[2] / "deploy" / "compose.yaml"
ENV_COMPOSE_FILE = "WINGMAN_COMPOSE_FILE"
ENV_FLEET = "WINGMAN_FLEET"
ENV_PREFIX = "WINGMAN_PREFIX"
DEFAULT_FLEET = "config/fleet.yaml"
DEFAULT_PREFIX = "wingman"
DEFAULT_API_URL = "http://127.0.0.1:8000"
DEFAULT_RUNS_DIR = "runs"


def add_file_arguments(parser: argparse.ArgumentParser, *, short_file: bool = True) -> None:
    """``-f FILE``, ``-p NAME``, ``--state-dir DIR``: which project.

    ``short_file=False`` leaves ``-f`` free (``wingman logs -f`` follows)."""
    parser.add_argument(
        *(("-f", "--file") if short_file else ("--file",)),
        metavar="FILE",
        help=f"compose file (env {ENV_COMPOSE_FILE}; default ./{DEFAULT_COMPOSE_FILES[0]})",
    )
    parser.add_argument(
        "-p",
        "--project-name",
        metavar="NAME",
        help="project name (default: the file's name:, else its directory's name)",
    )
    parser.add_argument(
        "--state-dir",
        metavar="DIR",
        help="run-state root (env WINGMAN_STATE_DIR; default $XDG_RUNTIME_DIR/wingman "
        "or /tmp/wingman-$UID)",
    )


def add_selection_arguments(parser: argparse.ArgumentParser) -> None:
    """What to run: the file, the fleet, profiles and substitutions."""
    add_file_arguments(parser)
    parser.add_argument(
        "--project-directory",
        metavar="DIR",
        help="where services run and relative paths start (default: the compose file's)",
    )
    parser.add_argument(
        "--fleet",
        "--config",
        dest="fleet",
        metavar="FILE",
        help=f"fleet file, ${{fleet}} (env {ENV_FLEET})",
    )
    parser.add_argument(
        "--drones",
        metavar="IDS",
        help="comma-separated drone ids to expand per-drone services for, "
        "instead of the fleet file's",
    )
    parser.add_argument(
        "--drones-per-process",
        type=_per_process,
        default=None,
        metavar="N|auto",
        help="drones one process of a per-drone service holds (default: the compose file's "
        "x-wingman.drones_per_process, else auto: one each up to 4 drones, else one "
        "process per core)",
    )
    parser.add_argument(
        "--sim", action="store_true", help="simulated fleet: enable profile 'sim' (else 'real')"
    )
    parser.add_argument(
        "--no-record", action="store_true", help="disable profile 'record' (on by default)"
    )
    parser.add_argument(
        "--profile",
        action="append",
        default=[],
        metavar="NAME",
        help="enable another profile (repeatable)",
    )
    parser.add_argument(
        "--prefix", help=f"Zenoh key prefix, ${{prefix}} (env {ENV_PREFIX}; default wingman)"
    )
    parser.add_argument(
        "--runs-dir",
        metavar="DIR",
        help=f"where recordings go, ${{runs_dir}} (default ./{DEFAULT_RUNS_DIR} of the "
        "directory this command runs in)",
    )
    parser.add_argument(
        "services",
        nargs="*",
        metavar="SERVICE",
        help="only these services and what they depend on",
    )


def compose_path(file: str | None) -> Path:
    """The compose file to use; LauncherError if there is none."""
    if file:
        return Path(file)
    env = os.environ.get(ENV_COMPOSE_FILE)
    if env:
        return Path(env)
    for name in DEFAULT_COMPOSE_FILES:
        if Path(name).is_file():
            return Path(name)
    if CHECKOUT_COMPOSE_FILE.is_file():
        return CHECKOUT_COMPOSE_FILE
    raise LauncherError(
        f"no compose file: none of {', '.join(DEFAULT_COMPOSE_FILES)} here; pass -f FILE"
    )


def fleet_path(args: argparse.Namespace, compose: ComposeFile, project_dir: Path) -> Path:
    """The fleet file, as an absolute path."""
    if args.fleet:
        return Path(args.fleet).resolve()
    env = os.environ.get(ENV_FLEET)
    if env:
        return Path(env).resolve()
    declared = compose.model.x_wingman.fleet
    if declared:
        return (compose.directory / declared).resolve()
    return (project_dir / DEFAULT_FLEET).resolve()


def _per_process(text: str) -> int | str:
    if text == "auto":
        return text
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be 'auto' or a whole number >= 1, got '{text}'")
    return value


def _drone_ids(args: argparse.Namespace, fleet: Path) -> tuple[list[str], str]:
    if args.drones:
        return [d.strip() for d in args.drones.split(",") if d.strip()], "--drones"
    try:
        from shared.fleet import load_fleet  # the fleet loader is only needed here
    except ImportError as exc:
        raise LauncherError(
            f"cannot read the fleet file ({exc}); pass --drones d1,d2 instead"
        ) from exc
    return [d.id for d in load_fleet(fleet).drones], str(fleet)


def _fleet_api_url(fleet: Path) -> str | None:
    """``${api_url}``: where the fleet file's ``api`` section serves, if the file reads."""
    try:
        from shared.fleet import load_fleet

        api = load_fleet(fleet).api
    except (ImportError, ConfigError):
        return None
    host = "127.0.0.1" if api.host in ("0.0.0.0", "") else api.host
    return f"http://{host}:{api.port}"


def load_plan(
    args: argparse.Namespace,
    *,
    python: str | None = None,
    fleet_as: str | None = None,
    runs_dir_as: str | None = None,
    environ: Mapping[str, str] | None = None,
) -> tuple[ComposeFile, Plan]:
    """Load, check and expand the compose file the options name.

    ``python`` is what ``${python}`` becomes (default: this interpreter);
    ``fleet_as`` what ``${fleet}`` becomes (default: the fleet file's path);
    ``runs_dir_as`` what ``${runs_dir}`` becomes (default: the runs directory).
    """
    environ = os.environ if environ is None else environ
    path = compose_path(args.file)
    compose = load_compose(path, environ)
    project_dir = (
        Path(args.project_directory) if args.project_directory else compose.directory
    ).resolve()
    fleet = fleet_path(args, compose, project_dir)
    profiles = active_profiles(sim=args.sim, record=not args.no_record, extra=args.profile)
    drones: list[str] = []
    source: str | None = None
    if needs_drones(compose, profiles):
        drones, source = _drone_ids(args, fleet)
    prefix = args.prefix or environ.get(ENV_PREFIX) or compose.model.x_wingman.prefix
    runs_dir = Path(getattr(args, "runs_dir", None) or DEFAULT_RUNS_DIR).resolve()
    variables = {
        "prefix": prefix or DEFAULT_PREFIX,
        "python": python or sys.executable,
        "fleet": fleet_as or str(fleet),
        "runs_dir": runs_dir_as or str(runs_dir),
    }
    api_url = (
        getattr(args, "api_url", None)
        or _fleet_api_url(fleet)
        or compose.model.x_wingman.api_url
        or DEFAULT_API_URL
    )
    variables["api_url"] = api_url
    plan = expand(
        compose,
        drones=drones,
        profiles=profiles,
        variables=variables,
        environ=environ,
        project=project_name(path, compose.model.name, args.project_name),
        project_dir=project_dir,
        api_url=api_url,
        drones_source=source,
        drones_per_process=getattr(args, "drones_per_process", None),
    )
    plan.fleet = str(fleet)
    plan.runs_dir = str(runs_dir)
    if args.services:
        plan = plan.select(args.services)
    return compose, plan


def preflight(compose: ComposeFile, plan: Plan, environ: Mapping[str, str]) -> None:
    """What would fail at start: missing programs, fleet file, working directories."""
    problems: list[Problem] = []
    for spec in plan.services.values():
        where = ("services", spec.template)
        cwd = plan.project_dir / spec.working_dir if spec.working_dir else plan.project_dir
        if not cwd.is_dir():
            problems.append(
                compose.problem((*where, "working_dir"), f"directory {cwd} does not exist")
            )
            continue
        program = spec.argv[0]
        path = environ.get("PATH", os.defpath)
        if "/" in program:
            found = (cwd / program).is_file() and os.access(cwd / program, os.X_OK)
        else:
            found = shutil.which(program, path=path) is not None
        if not found:
            problems.append(
                compose.problem((*where, "command"), f"program '{program}' not found (PATH={path})")
            )
        if spec.uses_fleet and plan.fleet and not Path(plan.fleet).is_file():
            problems.append(
                compose.problem(where, f"uses ${{fleet}}, but {plan.fleet} does not exist")
            )
    if problems:
        raise compose.error(problems)


def find_project(args: argparse.Namespace) -> RunDir:
    """The run state of the project the options name (for ps, down and logs)."""
    root = state_root(args.state_dir)
    if args.project_name:
        return RunDir(root, project_name(Path("."), None, args.project_name))
    try:
        path = compose_path(args.file)
    except LauncherError:
        path = None
    if path is not None:
        declared = None
        with contextlib.suppress(ConfigError):
            declared = load_compose(path).model.name
        return RunDir(root, project_name(path, declared))
    known = projects(root)
    if len(known) == 1:
        return RunDir(root, known[0])
    if not known:
        raise LauncherError(f"nothing has been started (no run state in {root})")
    raise LauncherError(f"which project? pass -p NAME (known: {', '.join(known)})")
