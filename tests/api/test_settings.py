"""Settings are checked at start-up: no token means loopback only."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import platformdirs
import pytest

from services.api.app import create_app
from services.api.errors import ApiSettingsError
from services.api.settings import ApiSettings, is_loopback, load_settings
from shared.fleet import ApiConfig
from tests.support.api import TOKEN, make_fleet, write_fleet
from tests.support.procs import ROOT, env_for_child, wingman_command


def test_the_defaults(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("WINGMAN_API_TOKEN", raising=False)
    api = make_fleet().api
    assert (api.host, api.port, api.token, api.cors_origins, api.stream_rate_hz) == (
        "127.0.0.1",
        8000,
        None,
        [],
        20.0,
    )
    db = api.effective_db_path
    assert db == platformdirs.user_data_path("wingman") / "wingman.sqlite3"
    assert ROOT not in db.parents  # never in the repository


@pytest.mark.parametrize("host", ["127.0.0.1", "127.8.9.1", "::1", "[::1]", "localhost"])
def test_loopback_hosts(host: str) -> None:
    assert is_loopback(host)


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.168.1.10", "example.org", ""])
def test_other_hosts(host: str) -> None:
    assert not is_loopback(host)


def test_no_token_off_loopback_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("WINGMAN_API_TOKEN", raising=False)
    with pytest.raises(ApiSettingsError) as info:
        load_settings(ApiConfig(), host="0.0.0.0")
    assert "host '0.0.0.0' is not a loopback address and no token is set" in str(info.value)
    assert load_settings(ApiConfig(token=TOKEN), host="0.0.0.0").token == TOKEN


def test_the_environment_overrides_the_file_token(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WINGMAN_API_TOKEN", "from-the-environment-123")
    assert load_settings(ApiConfig(token=TOKEN)).token == "from-the-environment-123"


@pytest.mark.parametrize("token", ["short", "has a space in it ......"])
def test_weak_tokens_are_refused(monkeypatch: pytest.MonkeyPatch, token: str) -> None:
    monkeypatch.setenv("WINGMAN_API_TOKEN", token)
    with pytest.raises(ApiSettingsError):
        load_settings(ApiConfig())


def test_create_app_checks_too(tmp_path: Path) -> None:
    with pytest.raises(ApiSettingsError):
        create_app(make_fleet(), ApiSettings(host="0.0.0.0", db_path=tmp_path / "db"))


def test_wingman_api_refuses_to_start_open_to_the_network(tmp_path: Path) -> None:
    fleet = write_fleet(tmp_path / "fleet.yaml", db_path=tmp_path / "db.sqlite3")
    done = subprocess.run(
        wingman_command("api", "--config", str(fleet), "--host", "0.0.0.0"),
        env=env_for_child({"WINGMAN_API_TOKEN": ""}),
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert done.returncode == 2
    assert "refusing to start the API" in done.stderr and "no token is set" in done.stderr
    assert not (tmp_path / "db.sqlite3").exists()


def test_cors_is_off_by_default_and_on_when_configured(make_api: Any) -> None:
    preflight = {
        "Origin": "http://dashboard.example",
        "Access-Control-Request-Method": "PUT",
    }
    with make_api() as api:
        r = api.client.options("/api/v1/formations/d1", headers=preflight)
        assert "access-control-allow-origin" not in r.headers
        r = api.client.get("/api/v1/drones", headers={"Origin": "http://dashboard.example"})
        assert "access-control-allow-origin" not in r.headers
    with make_api(cors_origins=("http://dashboard.example",)) as api:
        r = api.client.options("/api/v1/formations/d1", headers=preflight)
        assert r.headers["access-control-allow-origin"] == "http://dashboard.example"


def test_the_fleet_file_api_section_is_validated(tmp_path: Path) -> None:
    from shared.errors import ConfigError
    from shared.fleet import load_fleet

    path = write_fleet(tmp_path / "fleet.yaml", api={"port": 0, "stream_rate_hz": -1, "tok": 1})
    with pytest.raises(ConfigError) as info:
        load_fleet(path)
    locs = {loc for loc, _, _ in info.value.problems}
    assert {"api.port", "api.stream_rate_hz", "api.tok"} <= locs
