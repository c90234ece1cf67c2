"""The combined table, page and summary of an experiment, from made-up runs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from services.experiment.results import outcome, summarize, text_table, write
from services.experiment.runner import RunRecord, SlaveResult
from services.experiment.scenarios import scenario
from services.report.metrics import Metrics


def _metrics(settled: float | None) -> Metrics:
    return Metrics.model_validate(
        {
            **{k: None for k in Metrics.model_fields},
            "samples": 100,
            "flight_samples": 100,
            "flight_duration_s": 8.0,
            "initial_distance_m": 1.0,
            "initial_theta_deg": -10.0,
            "converged": settled is not None,
            "time_to_converge_s": settled,
            "overshoot_m": 0.02,
            "steady_window_s": 2.0,
            "steady_error_mean_m": 0.03,
            "failsafe_s": 0.0,
            "failsafe_hover_s": 0.0,
            "landing_s": 0.0,
            "failsafe_episodes": 0,
        }
    )


def _run(tmp: Path, law: str, settled: float | None, *, failed: bool = False) -> RunRecord:
    run_dir = tmp / law
    common: dict[str, Any] = {
        "scenario": "paper-fig4",
        "law": law,
        "mocap_hz": 60.0,
        "control_hz": 6.0 if law == "paper" else 30.0,
        "duration_s": 8.0,
        "run_dir": str(run_dir),
    }
    if failed:
        return RunRecord(**common, status="failed", error="timed out waiting for every link")
    return RunRecord(
        **common,
        status="completed",
        recording=str(run_dir / "run.mcap"),
        report=str(run_dir / "report" / "index.html"),
        slaves=[
            SlaveResult(
                drone="d1",
                master="pointer",
                metrics=_metrics(settled),
                reached_s=1.5,
                reached_translation_s=1.5,
                reached_yaw_s=0.7,
                mocap_hz=59.8,
                control_hz=29.9 if law == "default" else 6.0,
            )
        ],
        goal_met=settled is not None,
        goal_detail="converged" if settled is not None else "not converged: d1",
        timeline_s={"api_ready": 3.0, "assigned": 9.0},
    )


def test_the_table_sets_the_paper_beside_both_laws(tmp_path: Path) -> None:
    runs = [_run(tmp_path, "paper", None), _run(tmp_path, "default", 1.51)]
    summary = summarize(scenario("paper-fig4"), runs, short=True, duration_s=8.0, command="x")
    assert summary.ok  # the paper law need not converge; the default law must
    text = text_table(summary)
    lines = text.splitlines()
    paper = next(line for line in lines if line.startswith("paper (Sec. III)"))
    assert "6.00 s" in paper and "1.00 m" in paper
    default = next(line for line in lines if line.startswith("default "))
    assert "60 (59.8)" in default and "30 (29.9)" in default and "1.51 s" in default
    assert "paper: NOT met" in text and "default: met" in text
    json_path, html_path = write(summary, tmp_path)
    data = json.loads(json_path.read_text())
    assert data["reference"]["time_to_converge_s"] == 6.0
    assert [r["law"] for r in data["runs"]] == ["paper", "default"]
    page = html_path.read_text()
    assert "href='default/report/index.html'" in page
    assert "src='paper/report/trajectory.png'" in page
    assert "paper (Sec. III)" in page


def test_a_failed_run_or_a_default_law_that_misses_the_goal_is_not_ok(tmp_path: Path) -> None:
    failed = [_run(tmp_path, "paper", 3.0, failed=True), _run(tmp_path, "default", 1.5)]
    assert not outcome(failed)
    summary = summarize(scenario("paper-fig5"), failed, short=False, duration_s=8.0, command="x")
    assert "FAILED" in text_table(summary)
    assert "failed" in write(summary, tmp_path)[1].read_text()
    assert not outcome([_run(tmp_path, "paper", 3.0), _run(tmp_path, "default", None)])
    assert not outcome([])
    fig5 = next(
        line for line in text_table(summary).splitlines() if line.startswith("paper (Sec. III)")
    )
    assert "4.00 s" in fig5 and "6.00 s" in fig5  # translation 4 s, yaw about 6 s
