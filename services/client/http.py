"""A small HTTP client of the Wingman API (standard library only).

Every client role accepts ``--url`` and ``--config`` (the fleet file) and
``--token`` (env ``WINGMAN_API_TOKEN``). The API is found at, in order: ``--url``,
``$WINGMAN_API_URL``, the ``api`` host and port of the fleet file that ``--config``
or ``$WINGMAN_FLEET`` names, then http://127.0.0.1:8000.
"""

from __future__ import annotations

import argparse
import getpass
import json
import os
import urllib.error
import urllib.parse
import urllib.request
from typing import Any

from shared.errors import WingmanError
from shared.fleet import ENV_API_TOKEN, ENV_FLEET, add_fleet_argument, load_fleet

ENV_API_URL = "WINGMAN_API_URL"
DEFAULT_URL = "http://127.0.0.1:8000"
DEFAULT_REQUEST_TIMEOUT_S = 10.0


class ApiRequestError(WingmanError):
    """The API answered with an error; the message lists each problem and where it is."""

    def __init__(self, method: str, path: str, status: int, detail: Any) -> None:
        self.status = status
        self.detail = detail
        lines = []
        if isinstance(detail, list):
            for item in detail:
                loc = (
                    ".".join(str(p) for p in item.get("loc", [])) if isinstance(item, dict) else ""
                )
                msg = item.get("msg", item) if isinstance(item, dict) else item
                lines.append(f"  {loc}: {msg}" if loc else f"  {msg}")
        else:
            lines.append(f"  {detail}")
        super().__init__(f"{method} {path} -> HTTP {status}\n" + "\n".join(lines))


class ApiUnreachableError(WingmanError):
    """Nothing answered at the API's URL."""

    def __init__(self, url: str, reason: object) -> None:
        self.url = url
        super().__init__(
            f"cannot reach the Wingman API at {url}: {reason} (is it running? The URL comes "
            f"from --url, else ${ENV_API_URL}, else the fleet file's api.host and api.port "
            f"(--config or ${ENV_FLEET}), else {DEFAULT_URL})"
        )


class ApiClient:
    """Calls the API; returns decoded JSON, raises ApiRequestError on an error status."""

    def __init__(
        self,
        url: str = DEFAULT_URL,
        token: str | None = None,
        *,
        actor: str | None = None,
        timeout_s: float = 10.0,
    ) -> None:
        self.url = url.rstrip("/")
        self.token = token
        self.actor = actor
        self.timeout_s = timeout_s

    def request(
        self,
        method: str,
        path: str,
        body: Any = None,
        query: dict[str, Any] | None = None,
    ) -> Any:
        """``method path``; ``body`` is sent as JSON."""
        url = self.url + path
        if query:
            url += "?" + urllib.parse.urlencode(
                {k: str(v).lower() if isinstance(v, bool) else v for k, v in query.items()}
            )
        data = None if body is None else json.dumps(body).encode()
        headers = {"Accept": "application/json"}
        if data is not None:
            headers["Content-Type"] = "application/json"
        if self.token:
            headers["Authorization"] = f"Bearer {self.token}"
        if self.actor:
            headers["X-Wingman-Actor"] = self.actor
        req = urllib.request.Request(url, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout_s) as response:
                text = response.read().decode()
        except urllib.error.HTTPError as err:
            raw = err.read().decode(errors="replace")
            try:
                detail = json.loads(raw).get("detail", raw)
            except (ValueError, AttributeError):
                detail = raw or err.reason
            raise ApiRequestError(method, path, err.code, detail) from None
        except (urllib.error.URLError, OSError) as err:
            raise ApiUnreachableError(self.url, getattr(err, "reason", err)) from None
        return json.loads(text) if text else None

    def get(self, path: str, **query: Any) -> Any:
        return self.request("GET", path, query=query or None)

    def put(self, path: str, body: Any, **query: Any) -> Any:
        return self.request("PUT", path, body, query or None)

    def post(self, path: str, body: Any = None) -> Any:
        return self.request("POST", path, body)

    def post_query(self, path: str, **query: Any) -> Any:
        """POST with no body, the options in the query."""
        return self.request("POST", path, None, query or None)

    def delete(self, path: str) -> Any:
        return self.request("DELETE", path)

    def ready(self) -> bool:
        """Whether the API says it is ready (``GET /readyz``); False while it cannot say so."""
        try:
            return bool(self.get("/readyz").get("ready"))
        except (ApiUnreachableError, ApiRequestError):
            return False


def add_client_arguments(
    parser: argparse.ArgumentParser, *, again: bool = False, request_timeout: bool = True
) -> None:
    """``--url``, ``--config``, ``--token`` and ``--timeout`` (per request), shared by every
    client role.

    ``again``: a sub-command's copy of its parent's (``wingman formation set ... --config
    F``), which sets only what is given, so the parent's value or default stands.
    ``request_timeout=False`` leaves ``--timeout`` to the role (``wingman wait``)."""
    group = parser.add_argument_group("api")
    actions = [
        group.add_argument(
            "--url",
            default=None,
            help=f"the API's base URL (env {ENV_API_URL}; default: the fleet file's api host "
            f"and port if --config or {ENV_FLEET} names one, else {DEFAULT_URL})",
        ),
        add_fleet_argument(group),
        group.add_argument(
            "--token",
            default=os.environ.get(ENV_API_TOKEN),
            help=f"the API's bearer token (env {ENV_API_TOKEN})",
        ),
    ]
    if request_timeout:
        actions.append(
            group.add_argument(
                "--timeout",
                dest="request_timeout",
                type=float,
                default=DEFAULT_REQUEST_TIMEOUT_S,
                help="seconds per request",
            )
        )
    if again:
        for action in actions:
            action.default = argparse.SUPPRESS


def client_from(args: argparse.Namespace) -> ApiClient:
    """The client the options describe; the audit log names the caller 'cli:<user>'."""
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = "unknown"
    actor = "cli:" + "".join(c if c.isalnum() or c in "_.-" else "-" for c in user)[:60]
    try:
        url = api_url(args)
    except WingmanError as err:  # a fleet file that does not load: say so, exit 1
        raise SystemExit(f"wingman {args.role}: {err}") from None
    timeout_s = getattr(args, "request_timeout", DEFAULT_REQUEST_TIMEOUT_S)
    return ApiClient(url, args.token, actor=actor, timeout_s=timeout_s)


def api_url(args: argparse.Namespace) -> str:
    """``--url``, else ``$WINGMAN_API_URL``, else the fleet file's api host and port
    (``--config``, else ``$WINGMAN_FLEET``), else the default."""
    if args.url:
        return str(args.url)
    if os.environ.get(ENV_API_URL):
        return os.environ[ENV_API_URL]
    fleet_file = args.config or os.environ.get(ENV_FLEET)
    if fleet_file:
        api = load_fleet(fleet_file).api
        host = "127.0.0.1" if api.host in ("0.0.0.0", "::", "") else api.host
        return f"http://{host}:{api.port}"
    return DEFAULT_URL
