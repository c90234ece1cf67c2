"""``build_report``: a recording in, a directory of figures, a page and numbers out.

The directory gets ``trajectory.png``, one ``error-<slave>.png`` per slave,
``index.html`` and ``summary.json``; existing files of those names are replaced.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

from services.report.episode import NS_PER_S, Episode, episode_of
from services.report.figures import error_figure, trajectory_figure
from services.report.flight import load_flight
from services.report.html import write_html
from services.report.metrics import DEFAULT_STEADY_WINDOW_S, compute_metrics
from services.report.reference import PaperReference, paper_reference
from services.report.summary import (
    HTML_NAME,
    SUMMARY_NAME,
    TRAJECTORY_NAME,
    ReportSummary,
    SlaveReport,
    error_figure_name,
)
from shared.errors import WingmanError

log = logging.getLogger(__name__)


class EmptyRecordingError(WingmanError):
    """The recording holds no pose, status or assignment: there is nothing to report.

    Args:
        sources: the recording's files.
        from_s, to_s: the window asked for, if any.
    """

    def __init__(
        self, sources: Sequence[str | Path], from_s: float | None = None, to_s: float | None = None
    ) -> None:
        self.sources = [str(s) for s in sources]
        window = ""
        if from_s is not None or to_s is not None:
            start = "the start" if from_s is None else f"{from_s:g} s"
            end = "the end" if to_s is None else f"{to_s:g} s"
            window = f" between {start} and {end}"
        super().__init__(
            "no body pose, formation status or formation assignment"
            + window
            + " in "
            + ", ".join(self.sources)
        )


def build_report(
    paths: str | Path | Sequence[str | Path],
    out_dir: str | Path,
    reference: PaperReference | str | None = None,
    *,
    hold_s: float | None = None,
    steady_window_s: float = DEFAULT_STEADY_WINDOW_S,
    from_s: float | None = None,
    to_s: float | None = None,
) -> ReportSummary:
    """Write the report of a recording to ``out_dir`` and return its numbers.

    Args:
        paths: one MCAP file, several (one timeline), or a split recording's base name.
        out_dir: the report's directory, created if need be.
        reference: the paper's numbers to set beside the run: ``"fig4"``,
            ``"fig5"`` or a :class:`PaperReference`.
        hold_s: hold window of the time to converge, s; None: to the end.
        steady_window_s: the steady-error window W, s.
        from_s, to_s: report only this window, s since the recording's t0 (its
            first pose, status or assignment); None: from the start, to the end.

    Raises:
        FileNotFoundError: a recording is missing.
        mcap.exceptions.McapError: a file is not MCAP.
        EmptyRecordingError: nothing to report.
        ValueError: an unknown reference name or a bad window.
    """
    ref = paper_reference(reference)
    if not steady_window_s > 0:
        raise ValueError(f"the steady window must be positive, got {steady_window_s}")
    if hold_s is not None and not hold_s >= 0:
        raise ValueError(f"the hold window must not be negative, got {hold_s}")
    if from_s is not None and to_s is not None and not from_s < to_s:
        raise ValueError(f"--from {from_s:g} s must be before --to {to_s:g} s")
    flight = load_flight(paths)
    if flight.empty:
        raise EmptyRecordingError(flight.sources)
    t0 = flight.first_ns or 0
    if from_s is not None or to_s is not None:
        flight = flight.window(
            None if from_s is None else t0 + round(from_s * NS_PER_S),
            None if to_s is None else t0 + round(to_s * NS_PER_S),
        )
        if flight.empty:
            raise EmptyRecordingError(flight.sources, from_s, to_s)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    episodes: list[Episode] = [episode_of(flight, drone) for drone in flight.slaves]
    panels = trajectory_figure(flight, episodes, out / TRAJECTORY_NAME, t0)
    figures = [TRAJECTORY_NAME]
    slaves: list[SlaveReport] = []
    for episode in episodes:
        metrics = compute_metrics(
            episode.series, episode.tolerances, hold_s=hold_s, steady_window_s=steady_window_s
        )
        name = error_figure_name(episode.drone)
        error_figure(episode, metrics, out / name, ref)
        figures.append(name)
        slaves.append(
            SlaveReport(
                drone=episode.drone,
                master=episode.master,
                shape=episode.spec.shape if episode.spec is not None else None,
                revision=episode.revision,
                position_tolerance_m=episode.tolerances.position_m,
                yaw_tolerance_deg=episode.tolerances.yaw_deg,
                tolerances_from=episode.tolerances_from,
                start_ns=episode.start_ns,
                start_s=(episode.start_ns - t0) / NS_PER_S,
                figure=name,
                metrics=metrics,
            )
        )
        if not len(episode.series):
            log.warning("%s: no formation status in its episode", episode.drone)

    first, last = flight.first_ns or t0, flight.last_ns or t0
    summary = ReportSummary(
        sources=[str(s) for s in flight.sources],
        t0_ns=t0,
        from_s=from_s,
        to_s=to_s,
        duration_s=(last - first) / NS_PER_S,
        bodies=list(flight.bodies),
        slaves=slaves,
        figures=figures,
        trajectory_panels=panels,
        html=HTML_NAME,
        reference=ref,
        hold_s=hold_s,
        steady_window_s=steady_window_s,
    )
    (out / SUMMARY_NAME).write_text(summary.model_dump_json(indent=2) + "\n", encoding="utf-8")
    write_html(summary, out / HTML_NAME)
    return summary
