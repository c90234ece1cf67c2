"""``wingman report`` counts only flight (issue 15, item 10), on a real MCAP file.

The recording is what a lab day gives (10 Hz, t in s since its first message):
d1 is assigned behind the pointer at t = 0 while still on the ground, its
controller reporting ``holding: drone not flying`` with |T| = 1.005 m (the goal
is 1 m up); it takes off at 3 s (the climb until 4 s), closes in to |T| =
0.01 m by 5 s and holds that for a minute; ``land --all`` at 60 s (the descent
until 61 s), then it stands on the ground until 80 s, holding again at
1.005 m. Its telemetry says so, as a gateway's would: ctrl_state landed,
taking off, flying, landing, landed.

Counted from its take-off (4 s, when the controller takes over) it converged
0.9 s later, with a steady error of 0.010 m; counting the ground made it
"not converged" with a steady error of 1.005 m.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from services.cli import build_parser
from shared.ardrone.navdata import CtrlState, make_ctrl_state
from shared.keys import Keys
from shared.models import FormationAssignment, FormationSpec, FormationStatus, Telemetry
from shared.recording import FlightRecorder
from tests.support.procs import ROOT, env_for_child, wingman_command

T0 = 1_700_000_000_000_000_000
STEP_NS = 100_000_000
GROUND_M = 1.005


def _phase(t: float) -> tuple[CtrlState, bool]:
    if t < 3.0:
        return CtrlState.LANDED, False
    if t < 4.0:
        return CtrlState.TRANS_TAKEOFF, True
    if t < 60.0:
        return CtrlState.HOVERING, True
    if t < 61.0:
        return CtrlState.TRANS_LANDING, True
    return CtrlState.LANDED, False


def _distance(t: float) -> float:
    if t < 3.0 or t >= 61.0:
        return GROUND_M
    if t < 4.0:
        return GROUND_M - 0.5 * (t - 3.0)  # the climb
    if t < 5.0:
        return max(0.5 - 0.5 * (t - 4.0), 0.01)
    if t < 60.0:
        return 0.01
    return 0.01 + (t - 60.0)  # the descent, still tracking


def _record(path: Path) -> None:
    keys = Keys()
    spec = FormationSpec(master="pointer", shape="square", master_span_m=1.0)
    with FlightRecorder(path, keys=keys, fsync=False) as rec:

        def put(key: str, message: object, step: int) -> None:
            data = message.model_dump_json().encode()  # type: ignore[attr-defined]  # a model
            assert rec.write(key, data, T0 + step * STEP_NS)

        put(
            keys.formation("d1"),
            FormationAssignment(
                drone="d1", revision=1, spec=spec, assigned_at_ns=T0, assigned_by="test"
            ),
            0,
        )
        for step in range(0, 801):
            t = step / 10
            major, flying = _phase(t)
            put(
                keys.telemetry("d1"),
                Telemetry(
                    drone="d1",
                    stamp_ns=T0 + step * STEP_NS,
                    link="ok",
                    flying=flying,
                    ctrl_state=make_ctrl_state(major),
                ),
                step,
            )
            r = _distance(t)
            ground = not flying or major == CtrlState.TRANS_TAKEOFF
            put(
                keys.formation_status("d1"),
                FormationStatus(
                    drone="d1",
                    stamp_ns=T0 + step * STEP_NS,
                    revision=1,
                    state="holding" if ground or r <= 0.1 else "tracking",
                    translation=(0.0, 0.0, r),
                    distance_m=r,
                    theta=0.0,
                    converged=r <= 0.1 and not ground,
                    reason="drone not flying" if ground else "",
                ),
                step,
            )


@pytest.fixture(scope="module")
def lab_day(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("lab-day") / "lab-day.mcap"
    _record(path)
    return path


def _report(recording: Path, out: Path, *options: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        wingman_command("report", str(recording), "-o", str(out), *options),
        env=env_for_child(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_the_ground_before_take_off_and_after_landing_is_left_out(
    lab_day: Path, tmp_path: Path
) -> None:
    done = _report(lab_day, tmp_path / "all")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == (
        "d1: converged in 0.90 s, steady error 0.010 m, failsafe 0.00 s, 55.9 s in flight"
    )
    (d1,) = json.loads((tmp_path / "all" / "summary.json").read_text())["slaves"]
    assert d1["start_s"] == pytest.approx(4.0)  # the take-off, not the assignment at 0 s
    assert d1["metrics"]["converged"] is True
    assert d1["metrics"]["final_distance_m"] == pytest.approx(0.01)


def test_from_and_to_cut_a_window(lab_day: Path, tmp_path: Path) -> None:
    held = _report(lab_day, tmp_path / "held", "--from", "20", "--to", "50s")
    assert held.returncode == 0, held.stderr
    assert held.stdout.splitlines()[0] == (
        "d1: converged in 0.00 s, steady error 0.010 m, failsafe 0.00 s, 30.0 s in flight"
    )
    summary = json.loads((tmp_path / "held" / "summary.json").read_text())
    assert (summary["from_s"], summary["to_s"]) == (20.0, 50.0)
    assert summary["duration_s"] == pytest.approx(30.0)
    assert summary["slaves"][0]["start_s"] == pytest.approx(20.0)

    after = _report(lab_day, tmp_path / "no", "--from", "500")
    assert after.returncode == 1 and "between 500 s and the end" in after.stderr


def test_a_window_of_the_approach_or_of_the_ground_and_a_backwards_one(
    lab_day: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The same command in this process (each subprocess costs seconds on a loaded host)."""

    def report(*options: str) -> tuple[int, str]:
        argv = ["report", str(lab_day), "-o", str(tmp_path), *options]
        args = build_parser(argv).parse_args(argv)
        code = int(args._run(args))
        return code, capsys.readouterr().out

    code, out = report("--to", "4.5")
    assert code == 0 and out.startswith("d1: not converged, steady error 0.375 m")
    code, out = report("--from", "1m10s")
    assert code == 0 and out.splitlines()[0] == "d1: no status in flight"
    code, _ = report("--from", "50", "--to", "20")
    assert code == 2
