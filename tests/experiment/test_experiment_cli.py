"""``wingman experiment paper-fig4 --short -o DIR`` as a real subprocess, end to end.

Two runs (the paper law at 6 Hz, the default law at 30 Hz, mocap at 60 Hz),
each its own ``wingman up --sim`` graph on fresh ports and loopback addresses,
recorded and reported. The default law must converge; every file must be there.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests.support.procs import ROOT, env_for_child, wingman_command

pytestmark = pytest.mark.integration


def test_paper_fig4_short_converges_and_writes_the_reports(tmp_path: Path) -> None:
    out = tmp_path / "fig4"
    try:
        proc = subprocess.run(
            wingman_command("experiment", "paper-fig4", "--short", "-o", str(out)),
            env=env_for_child(),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=240,
        )
    except subprocess.TimeoutExpired as err:
        raise AssertionError(f"the experiment did not end: {err.stdout}") from None  # type: ignore[str-bytes-safe]  # text=True: a str
    logs = "\n".join(
        f"--- {p}\n{p.read_text(errors='replace')[-2000:]}"
        for p in sorted(out.glob("*/logs/*.log"))
        if p.stat().st_size
    )
    assert proc.returncode == 0, f"{proc.stdout}\n{proc.stderr}\n{logs}"

    summary = json.loads((out / "summary.json").read_text())
    assert (out / "index.html").is_file()
    assert summary["experiment"] == "paper-fig4" and summary["short"] is True and summary["ok"]
    assert summary["reference"]["time_to_converge_s"] == 6.0
    runs = {r["law"]: r for r in summary["runs"]}
    assert set(runs) == {"paper", "default"}
    for law, control_hz in (("paper", 6.0), ("default", 30.0)):
        run = runs[law]
        assert run["status"] == "completed", run["error"]
        assert (run["mocap_hz"], run["control_hz"]) == (60.0, control_hz)
        run_dir = out / law
        for name in ("run.mcap", "fleet.yaml", "compose.yaml", "launcher.log"):
            assert (run_dir / name).is_file(), name
        for name in ("index.html", "summary.json", "trajectory.png", "error-d1.png"):
            assert (run_dir / "report" / name).is_file(), name
        (slave,) = run["slaves"]
        # The rates really flown, measured from the recording over the episode.
        assert slave["mocap_hz"] == pytest.approx(60.0, rel=0.15)
        assert slave["control_hz"] == pytest.approx(control_hz, rel=0.2)
        assert slave["metrics"]["initial_distance_m"] == pytest.approx(1.0, abs=0.15)
        report = json.loads((run_dir / "report" / "summary.json").read_text())
        assert report["reference"]["name"] == "fig4"
    default = runs["default"]
    assert default["goal_met"] is True
    assert default["slaves"][0]["metrics"]["time_to_converge_s"] is not None
    assert default["slaves"][0]["reached_s"] < 8.0
    # The table is printed, the paper's row first.
    assert "paper (Sec. III)" in proc.stdout and "default: met: " in proc.stdout
    # Each verdict names its criterion, and says "met" only when it holds (issue 15).
    for law, run in runs.items():
        line = next(x for x in proc.stdout.splitlines() if x.startswith(f"  {law}: "))
        assert "|T| ≤ Δ = 0.1 m and |θ| ≤ δ = 3°" in line and "over the last 2 s" in line
        m = run["slaves"][0]["metrics"]
        settled, end = m["time_to_converge_s"], m["flight_end_s"]
        held = settled is not None and end - settled >= 2.0 - 1e-9
        assert line.startswith(f"  {law}: met: ") is held is run["goal_met"], line
        if held:
            assert m["steady_error_mean_m"] <= 0.1, line
