"""The report's one HTML page: the figures and a table of numbers per slave.

Self-contained: the style is inline, nothing is fetched from the network, and
the figures are ``<img>`` elements pointing at the PNG files next to the page,
so the directory can be copied or served as it is.
"""

from __future__ import annotations

from collections.abc import Callable
from html import escape
from pathlib import Path

from services.report.metrics import Metrics
from services.report.reference import PaperReference
from services.report.summary import TRAJECTORY_NAME, ReportSummary, SlaveReport

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 60em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; }
img { max-width: 100%; border: 1px solid #ddd; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.7em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f3f3f3; }
.note, dl { color: #555; font-size: 0.9em; }
dt { font-weight: bold; margin-top: 0.5em; }
"""

_DEFINITIONS = (
    (
        "Time to converge",
        "from the assignment (or the take-off after it) to the first sample after which "
        "|T| ≤ Δ and "
        "|θ| ≤ δ hold, in tracking or holding, to the end of the flight (or for the hold "
        "window); the translation and yaw times test one band each.",
    ),
    (
        "Overshoot",
        "how far the slave went past its goal along the direction it first "
        "approached it from, after first coming within Δ; the yaw overshoot is the same for θ.",
    ),
    ("Steady error", "mean and RMS of |T|, and mean |θ|, over the last W seconds of the flight."),
    ("Time in failsafe", "time in failsafe_hover or landing, each status holding until the next."),
    (
        "Flight",
        "the episode's statuses while the drone was in flight (its telemetry: not landed, "
        "taking off or landing), less a trailing run of landing or idle statuses; time on "
        "the ground, before the take-off or after the landing, is not counted.",
    ),
)


def _number(value: float | None, unit: str, digits: int = 2) -> str:
    if value is None:
        return "—"
    return f"{value:.{digits}f}{'' if unit == '°' else ' '}{unit}"


def _failsafe(m: Metrics) -> str:
    episodes = f"{m.failsafe_episodes} episode{'' if m.failsafe_episodes == 1 else 's'}"
    return (
        f"{m.failsafe_s:.2f} s ({episodes}; "
        f"hover {m.failsafe_hover_s:.2f} s, landing {m.landing_s:.2f} s)"
    )


def _seconds(value: float | None) -> str:
    return _number(value, "s")


def _row(cells: list[str], numeric_from: int = 1) -> str:
    out = []
    for i, cell in enumerate(cells):
        cls = ' class="num"' if i >= numeric_from else ""
        out.append(f"<td{cls}>{escape(cell)}</td>")
    return "<tr>" + "".join(out) + "</tr>"


Row = tuple[str, Callable[[Metrics], str], Callable[[PaperReference], str] | None]

_ROWS: tuple[Row, ...] = (
    (
        "Initial |T|",
        lambda m: _number(m.initial_distance_m, "m"),
        lambda r: _number(r.initial_distance_m, "m"),
    ),
    ("Initial θ", lambda m: _number(m.initial_theta_deg, "°", 1), None),
    (
        "Time to converge (|T| ≤ Δ and |θ| ≤ δ)",
        lambda m: _seconds(m.time_to_converge_s),
        lambda r: _seconds(r.time_to_converge_s),
    ),
    (
        "Translation converged (|T| ≤ Δ)",
        lambda m: _seconds(m.translation_converge_s),
        lambda r: _seconds(r.translation_converge_s),
    ),
    (
        "Yaw converged (|θ| ≤ δ)",
        lambda m: _seconds(m.yaw_converge_s),
        lambda r: _seconds(r.yaw_converge_s),
    ),
    ("Overshoot", lambda m: _number(m.overshoot_m, "m", 3), None),
    ("Yaw overshoot", lambda m: _number(m.yaw_overshoot_deg, "°", 1), None),
    ("Steady error, mean |T|", lambda m: _number(m.steady_error_mean_m, "m", 3), None),
    ("Steady error, RMS |T|", lambda m: _number(m.steady_error_rms_m, "m", 3), None),
    ("Steady error, mean |θ|", lambda m: _number(m.steady_yaw_error_deg, "°", 1), None),
    (
        "Time in failsafe",
        _failsafe,
        None,
    ),
    ("Final |T|", lambda m: _number(m.final_distance_m, "m", 3), None),
    ("Final θ", lambda m: _number(m.final_theta_deg, "°", 1), None),
    (
        "Flight",
        lambda m: f"{m.flight_duration_s:.2f} s, {m.flight_samples} of {m.samples} samples",
        None,
    ),
)


def slave_table(report: SlaveReport, reference: PaperReference | None = None) -> str:
    """One slave's numbers, with the paper's beside them if given."""
    m = report.metrics
    header = ["", "this run"] + (["paper"] if reference is not None else [])
    rows = ["<tr>" + "".join(f"<th>{escape(h)}</th>" for h in header) + "</tr>"]
    for label, ours, theirs in _ROWS:
        cells = [label, ours(m)]
        if reference is not None:
            cells.append(theirs(reference) if theirs is not None else "")
        rows.append(_row(cells))
    return (
        f'<table class="slave" id="table-{escape(report.drone)}">\n'
        + "\n".join(rows)
        + "\n</table>"
    )


def _slave_section(report: SlaveReport, summary: ReportSummary) -> str:
    tolerance_note = (
        " (FormationSpec defaults: no assignment recorded)"
        if report.tolerances_from == "default"
        else ""
    )
    master = escape(report.master) if report.master else "unknown"
    shape = escape(report.shape) if report.shape else "unknown shape"
    hold = "to the end of the flight" if summary.hold_s is None else f"for {summary.hold_s:g} s"
    return f"""
<section id="slave-{escape(report.drone)}">
<h2>{escape(report.drone)}</h2>
<p>Follows <b>{master}</b> ({shape}), assignment revision {report.revision}, measured
from {report.start_s:.2f} s into the recording (the assignment, or the take-off after it).
Δ = {report.position_tolerance_m:g} m,
δ = {report.yaw_tolerance_deg:g}°{escape(tolerance_note)}. Converged means held {hold};
steady error over the last {report.metrics.steady_window_s:g} s.</p>
<img src="{escape(report.figure)}" alt="|T| and θ of {escape(report.drone)} against time">
{slave_table(report, summary.reference)}
</section>"""


def _window(summary: ReportSummary) -> str:
    if summary.from_s is None and summary.to_s is None:
        return ""
    start = "the start" if summary.from_s is None else f"{summary.from_s:g} s"
    end = "the end" if summary.to_s is None else f"{summary.to_s:g} s"
    return f" (the window from {start} to {end})"


def render_html(summary: ReportSummary) -> str:
    """The whole page."""
    sources = ", ".join(escape(s) for s in summary.sources)
    reference = ""
    if summary.reference is not None:
        r = summary.reference
        reference = (
            f"<p>Compared with <b>{escape(r.title)}</b>"
            + (f": {escape(r.note)}" if r.note else "")
            + ".</p>"
        )
    trajectory = ""
    if TRAJECTORY_NAME in summary.figures:
        trajectory = (
            f'<h2>Trajectories</h2>\n<img src="{TRAJECTORY_NAME}" '
            'alt="xy trajectories: every body, then one panel per slave with its formation at '
            'the start and the end of its episode">'
        )
    slaves = "".join(_slave_section(s, summary) for s in summary.slaves) or (
        "<p>No formation status or assignment in this recording.</p>"
    )
    definitions = "".join(
        f"<dt>{escape(term)}</dt><dd>{escape(text)}</dd>" for term, text in _DEFINITIONS
    )
    bodies = ", ".join(escape(b) for b in summary.bodies) or "none"
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>Wingman flight report: {sources}</title>
<style>{_STYLE}</style>
</head>
<body>
<h1>Wingman flight report</h1>
<p class="note">Recording: {sources}. {summary.duration_s:.2f} s of data{_window(summary)};
bodies: {bodies}. Times are the recorder's log times.</p>
{reference}
{trajectory}
{slaves}
<h2>Definitions</h2>
<dl>{definitions}</dl>
<p class="note">Numbers also in <a href="summary.json">summary.json</a>.</p>
</body>
</html>
"""


def write_html(summary: ReportSummary, path: Path) -> Path:
    """Write the page to ``path``."""
    path.write_text(render_html(summary), encoding="utf-8")
    return path
