"""Children that die with the launcher: the parent-death signal, the sentinel, state files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from services.launcher.errors import LauncherError
from services.launcher.process import Sentinel, group_members, pid_alive
from services.launcher.state import RunDir, RunState, ServiceRecord, ServiceState, state_root
from tests.launcher.helpers import read_pid
from tests.support.procs import wait_for

ROOT = Path(__file__).resolve().parents[2]


def test_a_spawned_child_dies_with_its_parent_even_on_sigkill(work: Path) -> None:
    """Only PR_SET_PDEATHSIG at work here: this parent has no sentinel."""
    pidfile = work / "child.pid"
    parent_code = textwrap.dedent(
        f"""
        import asyncio, os, sys
        from pathlib import Path
        from services.launcher.process import spawn

        async def main():
            argv = [sys.executable, {str(work / "prog.py")!r}, "--pidfile", {str(pidfile)!r}]
            await spawn(argv, env=dict(os.environ), cwd=Path("."), capture=False)
            await asyncio.sleep(60)

        asyncio.run(main())
        """
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    parent = subprocess.Popen([sys.executable, "-c", parent_code], cwd=work, env=env)
    try:
        child = wait_for(lambda: read_pid(pidfile), timeout=15, what="the child")
        assert pid_alive(child)
        # The child is in its own session, not the parent's group: only the signal kills it.
        assert os.getpgid(child) == child != os.getpgid(parent.pid)
        parent.kill()
        parent.wait(timeout=5)
        wait_for(lambda: not pid_alive(child), timeout=5, what="the child to die")
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


def test_the_sentinel_kills_watched_groups_when_its_pipe_closes() -> None:
    def group() -> subprocess.Popen[bytes]:
        return subprocess.Popen(
            [sys.executable, "-c", "import time; time.sleep(60)"], start_new_session=True
        )

    kept, killed = group(), group()
    sentinel = Sentinel()
    sentinel.start()
    try:
        sentinel.watch(killed.pid)
        sentinel.watch(kept.pid)
        sentinel.forget(kept.pid)
        sentinel.close()  # as if the launcher had died: it kills what is still listed
        assert killed.wait(timeout=5) == -signal.SIGKILL
        assert kept.poll() is None
        assert group_members(kept.pid) == [kept.pid]
    finally:
        for p in (kept, killed):
            if p.poll() is None:
                p.kill()
            p.wait()


def test_state_file_is_replaced_atomically_and_the_lock_tells_who_runs(tmp_path: Path) -> None:
    rundir = RunDir(tmp_path / "root", "proj")
    assert not rundir.running() and rundir.read() is None
    rundir.acquire()
    try:
        state = RunState(
            project="proj",
            compose_file="compose.yaml",
            launcher_pid=os.getpid(),
            started_at=1.0,
            sim=True,
            prefix="wingman",
            drones=["d1"],
            log_dir=str(rundir.log_dir),
            running=True,
            updated_at=2.0,
            services={"gw-d1": ServiceRecord(state=ServiceState.RUNNING, pid=os.getpid())},
        )
        rundir.write(state)
        assert rundir.read() == state
        assert json.loads(rundir.state_file.read_text())["services"]["gw-d1"]["state"] == "running"
        assert [p.name for p in rundir.path.iterdir() if p.name.startswith(".")] == []
        other = RunDir(tmp_path / "root", "proj")
        assert other.running()
        with pytest.raises(LauncherError, match="already up"):
            other.acquire()
    finally:
        rundir.release()
    assert not RunDir(tmp_path / "root", "proj").running()
    assert (rundir.path.stat().st_mode & 0o777) == 0o700


def test_state_root_precedence(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("WINGMAN_STATE_DIR", raising=False)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    assert state_root() == tmp_path / "wingman"
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "absent"))
    assert state_root() == Path(f"/tmp/wingman-{os.getuid()}")
    monkeypatch.setenv("WINGMAN_STATE_DIR", str(tmp_path / "mine"))
    assert state_root() == tmp_path / "mine"
    assert state_root("/x") == Path("/x")
