"""The README's main command in its bounded mode: `wingman demo --headless-for`
exits 0 only if every slave of the chain pointer -> d1 -> d2 -> d3 converged.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.support.fleets import isolated_fleet
from tests.support.procs import env_for_child, wingman_command

pytestmark = pytest.mark.integration


def test_headless_demo_converges_every_slave(tmp_path: Path) -> None:
    fleet_file, _ = isolated_fleet(tmp_path)
    project = tmp_path / "project"
    project.mkdir()
    result = subprocess.run(
        wingman_command(
            "demo",
            "--config",
            str(fleet_file),
            "--headless-for",
            "40s",  # the chain converges in about 10 s alone; CI runs it beside the rest
            "--project-directory",
            str(project),
        ),
        env=env_for_child({"WINGMAN_STATE_DIR": str(tmp_path / "state")}),
        cwd=tmp_path,  # the recording goes to ./runs of where the demo is run
        capture_output=True,
        text=True,
        timeout=240,
    )
    tail = result.stdout[-2500:] + "\n--- stderr ---\n" + result.stderr[-2500:]
    assert result.returncode == 0, tail
    assert "every slave converged" in result.stdout, tail
    lines = {line.split(":")[0]: line for line in result.stdout.splitlines() if ": " in line}
    for drone in ("d1", "d2", "d3"):
        assert "converged = True" in lines[drone], tail
    recordings = list((tmp_path / "runs").glob("*.mcap"))
    assert recordings, "the default graph records the flight"
