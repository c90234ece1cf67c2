"""``wingman report`` as a real subprocess."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from tests.support.procs import ROOT, env_for_child, wingman_command


def wingman(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        wingman_command(*args),
        env=env_for_child(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_report_writes_the_page_the_figures_and_the_summary(recorded_run, tmp_path: Path) -> None:
    out = tmp_path / "report"
    done = wingman("report", str(recorded_run.path), "-o", str(out), "--paper-reference", "fig5")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        "d1: converged in 2.30 s, steady error 0.030 m, failsafe 0.40 s, 6.0 s in flight",
        "d2: converged in 3.80 s, steady error 0.050 m, failsafe 0.50 s, 6.0 s in flight",
        str(out / "index.html"),
    ]
    for name in ("index.html", "summary.json", "trajectory.png", "error-d1.png", "error-d2.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference"]["name"] == "fig5"
    assert summary["hold_s"] is None and summary["steady_window_s"] == 2.0
    assert [s["drone"] for s in summary["slaves"]] == ["d1", "d2"]


def test_report_options_and_the_default_directory(recorded_run, tmp_path: Path) -> None:
    copy = tmp_path / "flight.mcap"
    copy.write_bytes(recorded_run.path.read_bytes())
    done = wingman("report", str(copy), "--hold", "0.5", "--steady-window", "1")
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "flight-report" / "summary.json").read_text())
    assert summary["hold_s"] == 0.5 and summary["steady_window_s"] == 1.0
    assert summary["reference"] is None


def test_report_fails_cleanly_on_a_bad_recording(tmp_path: Path) -> None:
    missing = wingman("report", str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "r"))
    assert missing.returncode == 1
    assert "missing.mcap" in missing.stderr
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    bad = wingman("report", str(junk), "-o", str(tmp_path / "r"))
    assert bad.returncode == 1
    assert "not an MCAP file" in bad.stderr
    assert not (tmp_path / "r").exists()
    usage = wingman("report", str(junk), "--paper-reference", "fig9")
    assert usage.returncode == 2 and "fig9" in usage.stderr
