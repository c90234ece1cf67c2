"""What a report found, as data: ``summary.json`` next to the page and the figures."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from services.report.metrics import Metrics
from services.report.reference import PaperReference

#: File names inside a report's directory.
HTML_NAME = "index.html"
SUMMARY_NAME = "summary.json"
TRAJECTORY_NAME = "trajectory.png"


def error_figure_name(drone: str) -> str:
    """The error figure's file name of one slave (drone ids are safe in file names)."""
    return f"error-{drone}.png"


class TrajectoryPanel(BaseModel):
    """One panel of ``trajectory.png``: the overview (``slave`` None) or one slave's."""

    model_config = ConfigDict(frozen=True)

    title: str
    slave: str | None = Field(description="whose episode it shows; None: every body's path")
    master: str | None = Field(description="the slave's master, drawn with it")
    from_s: float | None = Field(description="the episode's start, s since t0")
    to_s: float | None = Field(description="the episode's end, s since t0")
    formations: list[Literal["start", "end"]] = Field(
        description="the formation polygons drawn (none without the master's segment)"
    )


class SlaveReport(BaseModel):
    """One slave: its assignment, its episode and its metrics."""

    model_config = ConfigDict(frozen=True)

    drone: str
    master: str | None = Field(description="the body it follows; None without an assignment")
    shape: str | None = Field(description="rectangle, square or trapezoid")
    revision: int = Field(description="the assignment revision measured")
    position_tolerance_m: float = Field(description="Δ, m")
    yaw_tolerance_deg: float = Field(description="δ, deg")
    tolerances_from: Literal["assignment", "default"]
    start_ns: int = Field(
        description="log time of the episode's start (the assignment, or the take-off after "
        "it, or --from), ns"
    )
    start_s: float = Field(description="the episode's start, s since the report's t0")
    figure: str = Field(description="its error figure, relative to the report directory")
    metrics: Metrics


class ReportSummary(BaseModel):
    """Everything a report computed."""

    model_config = ConfigDict(frozen=True)

    sources: list[str] = Field(description="the recording files given")
    t0_ns: int | None = Field(
        description="the recording's first pose, status or assignment, log time, ns: "
        "every time in seconds is since then"
    )
    from_s: float | None = Field(default=None, description="the window's start (--from), s")
    to_s: float | None = Field(default=None, description="the window's end (--to), s")
    duration_s: float = Field(description="first to last message reported (in the window), s")
    bodies: list[str] = Field(description="every body with a trajectory")
    slaves: list[SlaveReport]
    figures: list[str] = Field(description="every PNG written, relative to the directory")
    trajectory_panels: list[TrajectoryPanel] = Field(
        default_factory=list, description="what each panel of trajectory.png shows, in order"
    )
    html: str = HTML_NAME
    reference: PaperReference | None = None
    hold_s: float | None = Field(description="hold window of the time to converge; None: end")
    steady_window_s: float

    def slave(self, drone: str) -> SlaveReport:
        """The report of one slave.

        Raises:
            KeyError: the drone is not a slave of this report.
        """
        for report in self.slaves:
            if report.drone == drone:
                return report
        raise KeyError(drone)
