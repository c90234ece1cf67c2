"""The report's figures, after the paper's Figs. 4(c) and 4(d), as PNG files.

Drawn on :class:`matplotlib.figure.Figure` objects, never through pyplot, so no
GUI backend or global figure state is involved: each figure is rendered by the
Agg canvas, saved, and dropped.

- :func:`trajectory_figure`: one panel of every body's xy path, then one panel
  per slave over its episode: its and its master's paths and, if its master's
  segment is known, the formation polygon O -> p -> p2 -> p1 (the master's
  segment and the slave's goal, from :func:`shared.geometry.goal_segment`) at
  the start of the episode (grey, dashed, hollow corners) and at its end (the
  slave's colour, solid, filled), with the slave's own segment q1 -> q2 at both
  instants. A panel per slave keeps three slaves' polygons apart, and an
  earlier assignment's path out of the later one's panel.
- :func:`error_figure`: one slave's |T| (m) and θ (deg) against time since its
  assignment, with the Δ and δ bands shaded, failsafe time shaded red, the
  time to converge marked (and the time each band alone settled, where it
  differs), time on the ground shaded grey (not counted), and the paper's time
  if a reference is given.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from services.report.episode import NS_PER_S, Episode
from services.report.flight import BodyTrack, Flight
from services.report.metrics import FAILSAFE_STATES, Metrics, flight_samples
from services.report.reference import PaperReference
from services.report.summary import TrajectoryPanel
from shared.errors import GeometryError
from shared.geometry import goal_segment

#: Resolution of every PNG, dots per inch.
DPI = 100
#: Figure sizes, inches (pixels = inches * DPI): one trajectory panel, an error figure.
TRAJECTORY_PANEL_IN = (5.5, 5.0)
ERROR_SIZE_IN = (8.0, 5.5)
#: Slaves that get a trajectory panel of their own; the others only the overview.
MAX_SLAVE_PANELS = 15

_BAND = "tab:green"
_FAILSAFE = "tab:red"
_GROUND = "0.6"
_REFERENCE = "tab:purple"
_START = "0.45"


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


def _polygon(
    ax: Axes, master: np.ndarray, goal: np.ndarray, colour: str, style: str, fill: str, z: float
) -> None:
    """O -> p -> p2 -> p1 -> O, in xy, its corners marked (hollow: ``fill`` white)."""
    corners = np.array([master[0], master[1], goal[1], goal[0], master[0]])
    ax.plot(corners[:, 0], corners[:, 1], style, color=colour, lw=1.4, zorder=z)
    ax.plot(goal[:, 0], goal[:, 1], "x", color=colour, ms=8, mew=1.8, zorder=z + 0.5)
    ax.plot(
        corners[:4, 0], corners[:4, 1], "o", color=colour, mfc=fill, ms=5, ls="", zorder=z + 0.5
    )


def _segment(ax: Axes, segment: np.ndarray | None, colour: str, fill: str, z: float) -> None:
    if segment is not None:
        ax.plot(segment[:, 0], segment[:, 1], "-", color=colour, lw=3.0, zorder=z + 1)
        ax.plot(segment[:, 0], segment[:, 1], "o", color=colour, mfc=fill, ms=5, zorder=z + 1)


def _path(
    ax: Axes, track: BodyTrack, colour: str, label: str, window: tuple[int, int] | None = None
) -> bool:
    """A body's xy path (within ``window`` of log times, ns), start ○ and end ■."""
    keep = (
        np.ones(track.t_ns.shape, dtype=bool)
        if window is None
        else (track.t_ns >= window[0]) & (track.t_ns <= window[1])
    )
    xy = track.position[keep, :2]
    if not len(xy):
        return False
    ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=1.0, alpha=0.7, label=label, zorder=2)
    ax.plot(xy[0, 0], xy[0, 1], "o", color=colour, mfc="white", ms=7, zorder=2)
    ax.plot(xy[-1, 0], xy[-1, 1], "s", color=colour, ms=6, zorder=2)
    return True


def _finish(ax: Axes, title: str, handles: list[Line2D] | None = None) -> None:
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize="medium")
    ax.grid(True, alpha=0.3)
    mine, _ = ax.get_legend_handles_labels()
    if mine or handles:
        ax.legend(handles=[*mine, *(handles or [])], loc="best", fontsize="x-small")


def _episode_end_ns(flight: Flight, episode: Episode) -> int:
    """The end of a slave's episode: its last status in flight (the end of the flight,
    as its metrics count it); without one, its last status or pose, whichever is later."""
    flown = flight_samples(episode.series)
    if flown.size:
        return int(episode.t_ns[flown[-1]])
    slave = flight.bodies.get(episode.drone)
    ends = [int(t) for t in episode.t_ns[-1:]]
    if slave is not None and slave.t_ns.size:
        ends.append(int(slave.t_ns[-1]))
    return max(ends, default=episode.start_ns)


def _slave_panel(
    ax: Axes, flight: Flight, episode: Episode, colours: dict[str, str], t0_ns: int
) -> TrajectoryPanel:
    """One slave's episode: its and its master's paths over it, and its formation at the
    start (grey, dashed, hollow) and at the end (its colour, solid, filled)."""
    colour = colours[episode.drone]
    end_ns = _episode_end_ns(flight, episode)
    window = (episode.start_ns, end_ns)
    master_name, shape = episode.master, episode.shape
    master = flight.bodies.get(master_name) if master_name is not None else None
    slave = flight.bodies.get(episode.drone)
    if master is not None and master_name is not None:
        _path(ax, master, colours[master_name], f"{master_name} (master)", window)
    if slave is not None:
        _path(ax, slave, colour, episode.drone, window)
    from_s, to_s = (episode.start_ns - t0_ns) / NS_PER_S, (end_ns - t0_ns) / NS_PER_S
    drawn: list[Literal["start", "end"]] = []
    handles: list[Line2D] = []
    if master is not None and master.segment is not None and shape is not None:
        # The start above the end: where the master stood still they coincide, and
        # the grey dashes over the solid colour show both.
        moments: tuple[tuple[Literal["start", "end"], int, str, str, str, float], ...] = (
            ("start", episode.start_ns, _START, "--", "white", 6.0),
            ("end", end_ns, colour, "-", colour, 3.0),
        )
        for when, t_ns, edge, style, fill, z in moments:
            master_segment = master.segment_at(t_ns)
            if master_segment is None:
                continue
            try:
                goal = goal_segment(master_segment, shape)
            except GeometryError:
                continue
            _polygon(ax, master_segment, goal, edge, style, fill, z)
            _segment(ax, master_segment, edge, fill, z)
            if slave is not None:
                _segment(ax, slave.segment_at(t_ns), edge, fill, z)
            at = from_s if when == "start" else to_s
            handles.append(
                Line2D(
                    [], [], color=edge, ls=style, marker="o", mfc=fill, label=f"{when}, {at:.1f} s"
                )
            )
            drawn.append(when)
    if handles:
        handles.append(Line2D([], [], color="0.35", marker="x", ls="", label="goal p1, p2"))
    follows = f" behind {master_name}" if master_name else ""
    what = f", {episode.spec.shape}" if episode.spec is not None else ""
    title = (
        f"{episode.drone}{follows}{what} (revision {episode.revision}): {from_s:.1f}–{to_s:.1f} s"
    )
    _finish(ax, title, handles)
    return TrajectoryPanel(
        title=title,
        slave=episode.drone,
        master=master_name,
        from_s=from_s,
        to_s=to_s,
        formations=drawn,
    )


def trajectory_grid(panels: int) -> tuple[int, int]:
    """(rows, columns) of a trajectory figure of ``panels`` panels."""
    cols = 1 if panels <= 1 else 2 if panels <= 4 else 3
    return -(-panels // cols), cols


def trajectory_size_in(panels: int) -> tuple[float, float]:
    """The trajectory figure's size, inches, for ``panels`` panels."""
    rows, cols = trajectory_grid(panels)
    return (TRAJECTORY_PANEL_IN[0] * cols, TRAJECTORY_PANEL_IN[1] * rows)


def trajectory_figure(
    flight: Flight, episodes: Sequence[Episode], path: Path, t0_ns: int | None = None
) -> list[TrajectoryPanel]:
    """The xy trajectories (Fig. 4(c)), one panel per slave, and what each panel shows.

    The first panel has every body's whole path; then each slave (up to
    :data:`MAX_SLAVE_PANELS`) gets its own, over its episode only (so an earlier
    assignment's path is not drawn over it): its and its master's paths, and the
    formation polygon O -> p -> p2 -> p1 at the episode's start (grey, dashed,
    hollow corners) and at its end (the slave's colour, solid, filled).
    """
    shown = list(episodes[:MAX_SLAVE_PANELS])
    t0 = t0_ns if t0_ns is not None else (flight.first_ns or 0)
    figure = _new_figure(trajectory_size_in(1 + len(shown)))
    rows, cols = trajectory_grid(1 + len(shown))
    axes = figure.subplots(rows, cols, squeeze=False).ravel()
    colours = _colours(list(dict.fromkeys([*flight.bodies, *(e.drone for e in episodes)])))
    overview = axes[0]
    for name, track in flight.bodies.items():
        label = name if track.source == "pose" else f"{name} (sim truth)"
        _path(overview, track, colours[name], label)
    grey = "0.35"
    markers = [
        Line2D([], [], color=grey, marker="o", mfc="white", ls="", label="start"),
        Line2D([], [], color=grey, marker="s", ls="", label="end"),
    ]
    more = len(episodes) - len(shown)
    title = "Every body" + (f" ({more} more slaves not drawn)" if more > 0 else "")
    if not flight.bodies:
        overview.text(
            0.5, 0.5, "no poses recorded", ha="center", va="center", transform=overview.transAxes
        )
        markers = []
    _finish(overview, title, markers)
    panels = [
        TrajectoryPanel(title=title, slave=None, master=None, from_s=None, to_s=None, formations=[])
    ]
    for ax, episode in zip(axes[1:], shown, strict=False):
        panels.append(_slave_panel(ax, flight, episode, colours, t0))
    for ax in axes[1 + len(shown) :]:
        ax.set_axis_off()
    _save(figure, path)
    return panels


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
