"""The report's figures, after the paper's Figs. 4(c) and 4(d), as PNG files.

Drawn on :class:`matplotlib.figure.Figure` objects, never through pyplot, so no
GUI backend or global figure state is involved: each figure is rendered by the
Agg canvas, saved, and dropped.

- :func:`trajectory_figure`: every body's xy path; for each slave whose master's
  segment is known, the formation polygon O -> p -> p2 -> p1 (the master's
  segment and the slave's goal, from :func:`shared.geometry.goal_segment`) at
  the start of its episode (dashed) and at the end (solid), with the slave's
  own segment q1 -> q2 at both instants.
- :func:`error_figure`: one slave's |T| (m) and θ (deg) against time since its
  assignment, with the Δ and δ bands shaded, failsafe time shaded red, the
  time to converge marked (and the time each band alone settled, where it
  differs), time on the ground shaded grey (not counted), and the paper's time
  if a reference is given.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from services.report.episode import Episode
from services.report.flight import BodyTrack, Flight
from services.report.metrics import FAILSAFE_STATES, Metrics
from services.report.reference import PaperReference
from shared.errors import GeometryError
from shared.geometry import goal_segment

#: Resolution of every PNG, dots per inch.
DPI = 100
#: Figure sizes, inches (pixels = inches * DPI).
TRAJECTORY_SIZE_IN = (7.0, 6.0)
ERROR_SIZE_IN = (8.0, 5.5)

_BAND = "tab:green"
_FAILSAFE = "tab:red"
_GROUND = "0.6"
_REFERENCE = "tab:purple"


def _colours(names: Sequence[str]) -> dict[str, str]:
    return {name: f"C{i % 10}" for i, name in enumerate(names)}


def _new_figure(size: tuple[float, float]) -> Figure:
    figure = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, format="png", dpi=DPI)
    return path


def _polygon(ax: Axes, master: np.ndarray, goal: np.ndarray, colour: str, style: str) -> None:
    """O -> p -> p2 -> p1 -> O, in xy."""
    corners = np.array([master[0], master[1], goal[1], goal[0], master[0]])
    ax.plot(corners[:, 0], corners[:, 1], style, color=colour, lw=1.0, alpha=0.8)
    ax.plot(goal[:, 0], goal[:, 1], "x", color=colour, ms=7, mew=1.5)


def _segment(ax: Axes, segment: np.ndarray | None, colour: str) -> None:
    if segment is not None:
        ax.plot(segment[:, 0], segment[:, 1], "-o", color=colour, lw=2.5, ms=4)


def _draw_formation(ax: Axes, flight: Flight, episode: Episode, colours: dict[str, str]) -> bool:
    """Both polygons of one slave; False if its master's or its own segment is unknown."""
    master_name, shape = episode.master, episode.shape
    if master_name is None or shape is None:
        return False
    master: BodyTrack | None = flight.bodies.get(master_name)
    slave: BodyTrack | None = flight.bodies.get(episode.drone)
    if master is None or master.segment is None or slave is None or slave.segment is None:
        return False
    # The end: the slave's last pose, or its last status if that is later.
    end_ns = max([int(slave.t_ns[-1]), *(int(t) for t in episode.t_ns[-1:])])
    drew = False
    for t_ns, style in ((episode.start_ns, "--"), (end_ns, "-")):
        master_segment = master.segment_at(t_ns)
        if master_segment is None:
            continue
        try:
            goal = goal_segment(master_segment, shape)
        except GeometryError:
            continue
        colour = colours[episode.drone]
        _polygon(ax, master_segment, goal, colour, style)
        _segment(ax, master_segment, colours[master_name])
        _segment(ax, slave.segment_at(t_ns), colour)
        drew = True
    return drew


def trajectory_figure(flight: Flight, episodes: Sequence[Episode], path: Path) -> Path:
    """Every body's xy path and each slave's formation at its start and end (Fig. 4(c))."""
    figure = _new_figure(TRAJECTORY_SIZE_IN)
    ax = figure.add_subplot()
    colours = _colours(list(dict.fromkeys([*flight.bodies, *(e.drone for e in episodes)])))
    for name, track in flight.bodies.items():
        xy = track.position[:, :2]
        colour = colours[name]
        label = name if track.source == "pose" else f"{name} (sim truth)"
        ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=1.2, label=label)
        ax.plot(xy[0, 0], xy[0, 1], "o", color=colour, mfc="white", ms=7)
        ax.plot(xy[-1, 0], xy[-1, 1], "s", color=colour, ms=6)
    formations = [_draw_formation(ax, flight, e, colours) for e in episodes]
    handles, _ = ax.get_legend_handles_labels()
    grey = "0.35"
    handles += [
        Line2D([], [], color=grey, marker="o", mfc="white", ls="", label="start"),
        Line2D([], [], color=grey, marker="s", ls="", label="end"),
    ]
    if any(formations):
        handles += [
            Line2D([], [], color=grey, ls="--", label="formation at the start"),
            Line2D([], [], color=grey, ls="-", label="formation at the end"),
            Line2D([], [], color=grey, marker="x", ls="", label="goal p1, p2"),
        ]
    if not flight.bodies:
        ax.text(0.5, 0.5, "no poses recorded", ha="center", va="center", transform=ax.transAxes)
    else:
        ax.legend(handles=handles, loc="best", fontsize="small")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Trajectories (xy)")
    ax.grid(True, alpha=0.3)
    return _save(figure, path)


def _spans(t: np.ndarray, flags: Sequence[bool]) -> list[tuple[float, float]]:
    """(from, to) of each run of flagged samples, each holding until the next sample."""
    spans: list[tuple[float, float]] = []
    start: float | None = None
    for i, flagged in enumerate(flags):
        if flagged and start is None:
            start = float(t[i])
        elif not flagged and start is not None:
            spans.append((start, float(t[i])))
            start = None
    if start is not None:
        spans.append((start, float(t[-1])))
    return spans


def _mark(ax: Axes, at: float | None, colour: str, style: str, label: str) -> None:
    """A vertical line at ``at`` (if any), labelled ``label.format(at)``."""
    if at is not None:
        ax.axvline(at, color=colour, ls=style, lw=1.2, label=label.format(at))


def error_figure(
    episode: Episode,
    metrics: Metrics,
    path: Path,
    reference: PaperReference | None = None,
) -> Path:
    """One slave's |T| and θ against time, with the Δ and δ bands (Fig. 4(d))."""
    figure = _new_figure(ERROR_SIZE_IN)
    top, bottom = figure.subplots(2, 1, sharex=True)
    s, tol = episode.series, episode.tolerances
    t = s.t_s
    top.axhspan(0.0, tol.position_m, color=_BAND, alpha=0.15, label=f"Δ = {tol.position_m:g} m")
    bottom.axhspan(
        -tol.yaw_deg, tol.yaw_deg, color=_BAND, alpha=0.15, label=f"δ = ±{tol.yaw_deg:g}°"
    )
    if len(s):
        for axis, name in enumerate(("x", "y", "z")):
            top.plot(t, s.translation[:, axis], lw=0.8, alpha=0.6, label=f"T{name}")
        top.plot(t, s.distance_m, color="black", lw=1.6, label="|T|")
        bottom.plot(t, np.degrees(s.theta), color="black", lw=1.6, label="θ")
        for ax in (top, bottom):
            for n, (a, b) in enumerate(_spans(t, [x in FAILSAFE_STATES for x in s.states])):
                label = "failsafe hover or landing" if n == 0 and ax is top else None
                ax.axvspan(a, b, color=_FAILSAFE, alpha=0.15, label=label)
            for n, (a, b) in enumerate(_spans(t, (~s.airborne).tolist())):
                label = "on the ground (not counted)" if n == 0 and ax is top else None
                ax.axvspan(a, b, color=_GROUND, alpha=0.25, hatch="//", label=label)
    else:
        top.text(0.5, 0.5, "no formation status", ha="center", va="center", transform=top.transAxes)
    converge = metrics.time_to_converge_s
    for ax, alone, what in (
        (top, metrics.translation_converge_s, "|T| ≤ Δ"),
        (bottom, metrics.yaw_converge_s, "|θ| ≤ δ"),
    ):
        _mark(ax, converge, "black", "--", "converged at {:.2f} s")
        if alone is not None and alone != converge:
            _mark(ax, alone, "0.45", "-.", what + " from {:.2f} s")
    paper_translation = paper_yaw = None
    if reference is not None:
        # The paper gives either one time for both, or one for each (Fig. 5).
        paper_translation = reference.translation_converge_s or reference.time_to_converge_s
        paper_yaw = reference.yaw_converge_s or reference.time_to_converge_s
        _mark(top, paper_translation, _REFERENCE, ":", "paper: {:g} s")
        _mark(bottom, paper_yaw, _REFERENCE, ":", "paper: {:g} s")
    marks = [float(t[-1])] if len(s) else []
    marks += [
        v
        for v in (
            converge,
            metrics.translation_converge_s,
            metrics.yaw_converge_s,
            paper_translation,
            paper_yaw,
        )
        if v is not None
    ]
    right = max(marks, default=1.0)
    # A little room on the right, so that a mark at the very end shows.
    top.set_xlim(0.0, max(right * 1.03, 1e-3))
    top.set_ylabel("translation (m)")
    bottom.set_ylabel("θ (deg)")
    bottom.set_xlabel("time since the assignment, or the take-off after it (s)")
    following = f", following {episode.master}" if episode.master else ""
    top.set_title(f"{episode.drone}: formation error{following} (revision {episode.revision})")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small", ncols=2)
    return _save(figure, path)
