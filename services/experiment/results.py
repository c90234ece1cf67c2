"""An experiment's results: one table of every run beside the paper, as text, as
``DIR/summary.json`` and as ``DIR/index.html`` (linking each run's own report).

Times are seconds from the assignment (the paper's t = 0):

- *reached*: first time |T| ≤ Δ and |θ| ≤ δ together (the paper's stop
  condition: its loop stops iterating there); *T* and *θ* the same for one band;
- *settled*: the report's time to converge: in band from then on, to the end of
  the flight (None: it was not in band at the end);
- *overshoot*, *steady* (mean |T| over the last W s) and *failsafe* are the
  report's (``services/report/metrics.py``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from html import escape
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from services.experiment.runner import RunRecord, SlaveResult
from services.experiment.scenarios import DELTA_DEG, DELTA_M, L_M, LP_M, LQ_M, Scenario
from services.report.reference import PaperReference, paper_reference
from shared.host import describe_machine

HTML_NAME = "index.html"
SUMMARY_NAME = "summary.json"

COLUMNS = (
    "law",
    "mocap Hz",
    "control Hz",
    "slave",
    "|T|0",
    "θ0",
    "reached",
    "T",
    "θ",
    "settled",
    "overshoot",
    "steady",
    "failsafe",
)


class ExperimentSummary(BaseModel):
    """Everything one ``wingman experiment`` found."""

    model_config = ConfigDict(frozen=True)

    experiment: str
    title: str
    description: str
    notes: list[str] = Field(default_factory=list)
    short: bool
    duration_s: float = Field(description="each run, from the assignment to the end, s")
    parameters: dict[str, float] = Field(description="Lp, Lq, L (m), Δ (m), δ (deg)")
    reference: PaperReference | None = Field(description="the paper's trial, if any")
    goal: str
    runs: list[RunRecord]
    ok: bool = Field(description="every run completed and every default-law run met the goal")
    machine: str
    command: str


def outcome(runs: Sequence[RunRecord]) -> bool:
    """Every run completed, and every ``default``-law run met its goal."""
    return bool(runs) and all(
        r.status == "completed" and (r.law != "default" or r.goal_met) for r in runs
    )


def summarize(
    scenario: Scenario,
    runs: Sequence[RunRecord],
    *,
    short: bool,
    duration_s: float,
    command: str,
) -> ExperimentSummary:
    """The experiment's summary from its runs."""
    return ExperimentSummary(
        experiment=scenario.name,
        title=scenario.title,
        description=scenario.description,
        notes=list(scenario.notes),
        short=short,
        duration_s=duration_s,
        parameters={
            "Lp_m": LP_M,
            "Lq_m": LQ_M,
            "L_m": L_M,
            "delta_position_m": DELTA_M,
            "delta_yaw_deg": DELTA_DEG,
        },
        reference=paper_reference(scenario.reference),
        goal=scenario.goal.describe(scenario.steady_window_s),
        runs=list(runs),
        ok=outcome(runs),
        machine=describe_machine(),
        command=command,
    )


def _s(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f} s"


def _m(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f} m"


def _deg(value: float | None) -> str:
    if value is None:
        return "—"
    return "0.0°" if abs(value) < 0.05 else f"{value:+.1f}°"


def _hz(configured: float, measured: float | None) -> str:
    return f"{configured:g}" if measured is None else f"{configured:g} ({measured:.1f})"


def slave_row(run: RunRecord, slave: SlaveResult) -> list[str]:
    """One row of the table."""
    m = slave.metrics
    return [
        run.law,
        _hz(run.mocap_hz, slave.mocap_hz),
        _hz(run.control_hz, slave.control_hz),
        slave.drone,
        _m(m.initial_distance_m, 2),
        _deg(m.initial_theta_deg),
        _s(slave.reached_s),
        _s(slave.reached_translation_s),
        _s(slave.reached_yaw_s),
        _s(m.time_to_converge_s),
        _m(m.overshoot_m),
        _m(m.steady_error_mean_m),
        _s(m.failsafe_s),
    ]


def paper_row(ref: PaperReference) -> list[str]:
    """The paper's own numbers, in the table's columns (— where it gives none)."""
    return [
        "paper (Sec. III)",
        "60",
        "6",
        "AR.Drone 2.0",
        _m(ref.initial_distance_m, 2),
        "—",
        _s(ref.time_to_converge_s),
        _s(ref.translation_converge_s),
        _s(ref.yaw_converge_s),
        "—",
        "—",
        "—",
        "—",
    ]


def rows(summary: ExperimentSummary) -> list[list[str]]:
    """Every row: the paper's first, if it has one, then each run's slaves."""
    out: list[list[str]] = []
    if summary.reference is not None:
        out.append(paper_row(summary.reference))
    for run in summary.runs:
        if run.status != "completed":
            out.append([run.law, f"{run.mocap_hz:g}", f"{run.control_hz:g}", "FAILED"] + [""] * 9)
            continue
        out.extend(slave_row(run, s) for s in run.slaves)
    return out


def text_table(summary: ExperimentSummary) -> str:
    """The table, aligned, with each run's verdict under it."""
    table = [list(COLUMNS), *rows(summary)]
    widths = [max(len(r[i]) for r in table) for i in range(len(COLUMNS))]
    lines = [
        f"{summary.experiment}: {summary.title}"
        + (" (--short)" if summary.short else "")
        + f", {summary.duration_s:g} s a run",
        "  ".join(c.ljust(w) for c, w in zip(table[0], widths, strict=True)),
        "  ".join("-" * w for w in widths),
    ]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in table[1:]]
    lines.append("")
    lines.append(f"goal: {summary.goal}")
    for run in summary.runs:
        if run.status == "completed":
            verdict = "met" if run.goal_met else "NOT met"
            lines.append(f"  {run.law}: {verdict}: {run.goal_detail}; report {run.report}")
        else:
            lines.append(f"  {run.law}: FAILED: {run.error}")
    lines.append(
        "Hz: configured (measured in the episode: the slave's poses, its controller's commands)."
    )
    return "\n".join(lines)


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 72em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; }
img { max-width: 48%; border: 1px solid #ddd; margin: 0.2em; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.paper td { background: #fff8e0; }
th { background: #f3f3f3; }
.note, dl { color: #555; font-size: 0.9em; }
.ok { color: #176f2c; } .bad { color: #a31515; }
"""

_DEFINITIONS = (
    ("reached", "first time |T| ≤ Δ and |θ| ≤ δ together: the paper's stop condition."),
    ("T, θ", "first time |T| ≤ Δ, and first time |θ| ≤ δ (the paper's Fig. 5 gives both)."),
    ("settled", "the report's time to converge: in band from then on to the end of the flight."),
    ("overshoot", "how far the slave went past its goal along its first approach, m."),
    ("steady", "mean |T| over the last W s of the flight."),
    ("failsafe", "time in failsafe_hover or landing (e.g. a motion-capture gap > 200 ms)."),
    ("Hz", "configured, and in brackets measured over the episode from the recording."),
)


def _relative(path: str | None, base: Path) -> str | None:
    if path is None:
        return None
    try:
        return os.path.relpath(path, base)
    except ValueError:
        return path


def html_page(summary: ExperimentSummary, out_dir: Path) -> str:
    """The combined page; links and figures are relative to ``out_dir``."""
    head = "".join(f"<th>{escape(c)}</th>" for c in COLUMNS)
    body = []
    first = summary.reference is not None
    for row in rows(summary):
        cls = ' class="paper"' if first else ""
        first = False
        cells = "".join(
            f"<td{' class=num' if i >= 4 else ''}>{escape(c)}</td>" for i, c in enumerate(row)
        )
        body.append(f"<tr{cls}>{cells}</tr>")
    runs = []
    for run in summary.runs:
        report = _relative(run.report, out_dir)
        if run.status != "completed":
            runs.append(
                f"<h2>{escape(run.law)} law: <span class=bad>failed</span></h2>"
                f"<p>{escape(run.error or '')}</p>"
                f"<p class=note>Logs: {escape(_relative(run.run_dir, out_dir) or '')}/logs</p>"
            )
            continue
        verdict = "<span class=ok>goal met</span>"
        if not run.goal_met:
            verdict = "<span class=bad>goal not met</span>"
        assert report is not None
        report_dir = os.path.dirname(report)
        figures = [f"{report_dir}/trajectory.png"] + [
            f"{report_dir}/error-{s.drone}.png" for s in run.slaves[:1]
        ]
        steps = ", ".join(f"{k} {v:.1f} s" for k, v in run.timeline_s.items())
        runs.append(
            f"<h2>{escape(run.law)} law: {verdict}</h2>"
            f"<p>{escape(run.goal_detail or '')}. Mocap {run.mocap_hz:g} Hz, control "
            f"{run.control_hz:g} Hz. <a href='{escape(report)}'>Its report</a>, "
            f"recording <code>{escape(_relative(run.recording, out_dir) or '')}</code>.</p>"
            + "".join(f"<img src='{escape(f)}' alt='{escape(f)}'>" for f in figures)
            + f"<p class=note>Timeline (s since the launcher started): {escape(steps)}; "
            f"{run.pointer_poses_sent} pointer poses put; {run.wall_s:.0f} s wall.</p>"
        )
    params = summary.parameters
    notes = "".join(f"<li>{escape(n)}</li>" for n in summary.notes)
    definitions = "".join(f"<dt>{escape(k)}</dt><dd>{escape(v)}</dd>" for k, v in _DEFINITIONS)
    ref = summary.reference
    ref_note = f"<p class=note>{escape(ref.title)}: {escape(ref.note)}.</p>" if ref else ""
    overall = "<span class=ok>OK</span>" if summary.ok else "<span class=bad>NOT OK</span>"
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>{escape(summary.experiment)}: {escape(summary.title)}</title>
<style>{_STYLE}</style></head><body>
<h1>{escape(summary.experiment)}: {escape(summary.title)}</h1>
<p>{escape(summary.description)}</p>
<p>Lp = {params["Lp_m"]:g} m, Lq = {params["Lq_m"]:g} m, L = {params["L_m"]:g} m,
Δ = {params["delta_position_m"]:g} m, δ = {params["delta_yaw_deg"]:g}°;
{summary.duration_s:g} s a run{" (--short)" if summary.short else ""}. Goal: {escape(summary.goal)}:
{overall} (the default law must meet it).</p>
<table><tr>{head}</tr>{"".join(body)}</table>
{ref_note}
<dl>{definitions}</dl>
{f"<ul class=note>{notes}</ul>" if notes else ""}
{"".join(runs)}
<p class=note>Simulated fleet (<code>wingman up --sim</code>), {escape(summary.machine)}.
<code>{escape(summary.command)}</code></p>
</body></html>
"""


def write(summary: ExperimentSummary, out_dir: Path) -> tuple[Path, Path]:
    """Write ``summary.json`` and ``index.html`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / SUMMARY_NAME
    html_path = out_dir / HTML_NAME
    json_path.write_text(summary.model_dump_json(indent=2) + "\n", encoding="utf-8")
    html_path.write_text(html_page(summary, out_dir), encoding="utf-8")
    return json_path, html_path
