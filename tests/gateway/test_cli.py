"""The gateway and sim roles on the ``wingman`` command line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from services.gateway.udp import bind_udp, default_local_host, parse_bind
from tests.support.ardrone import write_fleet
from tests.support.procs import env_for_child


def wingman(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "services", *args],
        env=env_for_child(),
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_help_lists_the_roles() -> None:
    out = wingman("--help").stdout
    assert "gateway" in out and "sim" in out
    assert "--address" in wingman("gateway", "--help").stdout
    assert "--seed" in wingman("sim", "--help").stdout


def test_bad_arguments_are_reported(tmp_path: Path) -> None:
    path, _ = write_fleet(tmp_path)
    unknown = wingman("gateway", "--config", str(path), "--drone", "d9")
    assert unknown.returncode == 2 and "known: d1" in unknown.stderr
    bad = wingman("gateway", "--config", str(path), "--drone", "d1", "--address", "1.2.3")
    assert bad.returncode == 2 and "not an IPv4 address" in bad.stderr
    bad = wingman("gateway", "--config", str(path), "--drone", "d1", "--at-bind", "x:y")
    assert bad.returncode == 2


def test_bind_helpers() -> None:
    assert parse_bind("127.0.0.1:0") == ("127.0.0.1", 0)
    assert parse_bind(":5556") == ("0.0.0.0", 5556)
    assert parse_bind("10.0.0.2") == ("10.0.0.2", 0)
    for bad in ("300.1.1.1:1", "127.0.0.1:70000", "host:1"):
        with pytest.raises(ValueError):
            parse_bind(bad)
    assert default_local_host("127.0.1.3") == "127.0.0.1"
    assert default_local_host("192.168.1.1") == "0.0.0.0"
    with bind_udp("127.0.0.1", 0) as first:
        port = first.getsockname()[1]
        assert port != 0
        with pytest.raises(OSError):  # taken: a clear error, no silent second choice
            bind_udp("127.0.0.1", port)
