"""The API's settings, from the fleet file's ``api`` section, the environment and the
command line, checked once at start-up.

The API refuses to start when it would accept changes from the network without
a token: with no token it must be bound to a loopback address.
"""

from __future__ import annotations

import ipaddress
import os
import re
import socket
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from services.api.errors import ApiSettingsError
from shared.fleet import ENV_API_TOKEN, ApiConfig

MIN_TOKEN_LENGTH = 16
#: set by ``wingman up`` for its services: the id of that run (see FormationService.restore)
ENV_RUN = "WINGMAN_RUN"
#: set by ``wingman up --restore``: the new run keeps the formations in force
ENV_RESTORE = "WINGMAN_RESTORE_FORMATIONS"
LOOPBACK_NAMES = {"localhost", "ip6-localhost"}


class ApiSettings(BaseModel):
    """The settings in force for one API process."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    token: str | None = None
    db_path: Path
    cors_origins: tuple[str, ...] = ()
    stream_rate_hz: float = Field(default=20.0, gt=0, le=1000)
    instance: str = "main"
    run: str | None = Field(
        default=None, description="the `wingman up` run this API belongs to (env WINGMAN_RUN)"
    )
    keep_formations: bool = Field(
        default=False,
        description="a new run keeps the formations in force (`wingman up --restore`)",
    )

    @property
    def loopback(self) -> bool:
        """Whether ``host`` only accepts connections from this machine."""
        return is_loopback(self.host)


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'; False for anything else, names included."""
    if host.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def default_instance() -> str:
    """This host's name as a key chunk, or 'main' if it has none usable."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "-", socket.gethostname())[:64].strip("-.")
    return name or "main"


def load_settings(
    api: ApiConfig,
    *,
    host: str | None = None,
    port: int | None = None,
    db_path: Path | None = None,
    instance: str | None = None,
) -> ApiSettings:
    """The settings in force: command line over environment over fleet file.

    Raises ApiSettingsError listing every problem.
    """
    settings = ApiSettings(
        host=host if host is not None else api.host,
        port=port if port is not None else api.port,
        token=api.effective_token,
        db_path=db_path if db_path is not None else api.effective_db_path,
        cors_origins=tuple(api.cors_origins),
        stream_rate_hz=api.stream_rate_hz,
        instance=instance or default_instance(),
        run=os.environ.get(ENV_RUN) or None,
        keep_formations=os.environ.get(ENV_RESTORE) == "1",
    )
    check(settings)
    return settings


def check(settings: ApiSettings) -> None:
    """Raise ApiSettingsError if ``settings`` are unsafe."""
    problems: list[str] = []
    if settings.token is None and not settings.loopback:
        problems.append(
            f"host {settings.host!r} is not a loopback address and no token is set: "
            f"set {ENV_API_TOKEN} (or api.token) or bind to 127.0.0.1"
        )
    if settings.token is not None and len(settings.token) < MIN_TOKEN_LENGTH:
        problems.append(f"the API token must be at least {MIN_TOKEN_LENGTH} characters")
    if settings.token is not None and any(c.isspace() for c in settings.token):
        problems.append("the API token must not contain whitespace")
    if not re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", settings.instance):
        problems.append(f"instance {settings.instance!r} is not a valid key chunk")
    if problems:
        raise ApiSettingsError(problems)
