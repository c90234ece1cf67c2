"""deploy/zenoh: the shipped configs load, routers join across "hosts", and the
secure profile lets only controllers and the API put on cmd keys.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from contextlib import AbstractContextManager
from pathlib import Path
from subprocess import Popen

import pytest
import zenoh

from shared.bus import TX_QUEUE, Bus, ZenohOptions
from tests.support.procs import ROOT, free_port, port_open, running, wait_for, wingman_command

pytestmark = pytest.mark.integration
DEPLOY = ROOT / "deploy" / "zenoh"


@pytest.mark.parametrize("name", sorted(p.name for p in DEPLOY.glob("*.json5")))
def test_every_shipped_config_loads(name: str) -> None:
    zenoh.Config.from_file(str(DEPLOY / name))


@pytest.mark.parametrize("name", sorted(p.name for p in DEPLOY.glob("*.json5")))
def test_every_shipped_config_has_the_transmit_queues_of_a_session_without_one(
    name: str,
) -> None:
    """A config file replaces shared/bus.py's TX_QUEUE: each shipped one says the same."""
    shipped = zenoh.Config.from_file(str(DEPLOY / name))
    ours = ZenohOptions().to_config()
    for path in TX_QUEUE:
        assert shipped.get_json(path) == ours.get_json(path) == json.dumps(TX_QUEUE[path])


def start_router(
    args: list[str], log: Path, cwd: Path = ROOT
) -> AbstractContextManager[Popen[bytes]]:
    """A real `wingman router` subprocess with these arguments."""
    return running(wingman_command("router", *args), log=log, cwd=cwd)


def test_two_routers_join_two_hosts(tmp_path: Path) -> None:
    """Host A and host B each run a router; B's router connects to A's."""
    a, b = free_port(), free_port()
    cfg = str(DEPLOY / "multi-host-router.json5")
    with start_router(
        ["--zenoh-config", cfg, "--listen", f"tcp/127.0.0.1:{a}"], tmp_path / "a.log"
    ):
        wait_for(lambda: port_open(a), timeout=20, what="router A")
        with start_router(
            [
                "--zenoh-config",
                cfg,
                "--listen",
                f"tcp/127.0.0.1:{b}",
                "--connect",
                f"tcp/127.0.0.1:{a}",
            ],
            tmp_path / "b.log",
        ):
            wait_for(lambda: port_open(b), timeout=20, what="router B")
            got: list[bytes] = []
            with (
                Bus(ZenohOptions(connect=(f"tcp/127.0.0.1:{a}",))) as on_a,
                Bus(ZenohOptions(connect=(f"tcp/127.0.0.1:{b}",))) as on_b,
            ):
                on_b.subscribe_raw(on_b.keys.body_pose("d1"), lambda _key, data: got.append(data))

                def delivered() -> bool:
                    on_a.put(on_a.keys.body_pose("d1"), b"{}")
                    return bool(got)

                wait_for(delivered, timeout=20, interval=0.1, what="a put on A seen on B")


def secure_options(role: str, port: int, tmp: Path) -> ZenohOptions:
    return ZenohOptions(
        connect=(f"tls/127.0.0.1:{port}",), config_file=tmp / f"client-{role}.json5"
    )


def test_secure_profile_lets_only_commanders_put_commands(tmp_path: Path) -> None:
    if shutil.which("openssl") is None:
        pytest.fail("openssl is needed to make the test certificates")
    subprocess.run(
        [str(DEPLOY / "make-certs.sh"), str(tmp_path / "certs"), "router", "controller", "viewer"],
        check=True,
        capture_output=True,
    )
    shutil.copy(DEPLOY / "secure-router.json5", tmp_path)
    client_text = (DEPLOY / "secure-client.json5").read_text()
    for role in ("controller", "viewer"):
        text = client_text.replace("certs/controller", f"{tmp_path}/certs/{role}")
        text = text.replace('"certs/ca.pem"', f'"{tmp_path}/certs/ca.pem"')
        (tmp_path / f"client-{role}.json5").write_text(text)
    port = free_port()
    with start_router(
        ["--zenoh-config", "secure-router.json5", "--listen", f"tls/127.0.0.1:{port}"],
        tmp_path / "router.log",
        cwd=tmp_path,
    ):
        wait_for(lambda: port_open(port), timeout=20, what="secure router")
        got: list[tuple[str, bytes]] = []
        with (
            Bus(secure_options("viewer", port, tmp_path)) as watcher,
            Bus(secure_options("controller", port, tmp_path)) as controller,
            Bus(secure_options("viewer", port, tmp_path)) as viewer,
        ):
            watcher.subscribe_raw("wingman/**", lambda key, data: got.append((key, data)))

            def seen(payload: bytes) -> bool:
                return any(p == payload for _, p in got)

            def controller_cmd() -> bool:
                controller.put("wingman/drones/d1/cmd", b"ctl")
                return seen(b"ctl")

            wait_for(controller_cmd, timeout=20, interval=0.1, what="controller's command")
            viewer.put("wingman/drones/d1/cmd", b"viewer-cmd")

            def viewer_pose() -> bool:
                viewer.put("wingman/bodies/d1/pose", b"viewer-pose")
                return seen(b"viewer-pose")

            wait_for(viewer_pose, timeout=20, interval=0.1, what="viewer's pose")
        assert not seen(b"viewer-cmd"), "the ACL let a viewer put a command"
