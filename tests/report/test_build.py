"""``build_report`` on a short recorded run with known answers (see conftest.py)."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from services.report import ReportSummary, build_report
from services.report.build import EmptyRecordingError
from services.report.figures import DPI, ERROR_SIZE_IN, trajectory_size_in
from services.report.flight import load_flight
from services.report.html import render_html
from shared.errors import WingmanError
from shared.recording import FlightRecorder

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class Page(HTMLParser):
    """The images, tables and their rows of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.tables: dict[str, list[list[str]]] = {}
        self._table: str | None = None
        self._row: list[str] | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "img":
            self.images.append(a["src"] or "")
        elif tag == "table":
            self._table = a.get("id") or ""
            self.tables[self._table] = []
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None and self._table is not None:
            self.tables[self._table].append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None


def parse(html: str) -> Page:
    page = Page()
    page.feed(html)
    return page


def assert_png(path: Path, size_in: tuple[float, float]) -> None:
    assert path.read_bytes()[:8] == PNG_MAGIC
    image = imread(path)
    assert image.shape[:2] == (round(size_in[1] * DPI), round(size_in[0] * DPI))
    assert float(np.std(image)) > 0.0  # something was drawn


@pytest.fixture(scope="module")
def report(recorded_run, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ReportSummary]:
    out = tmp_path_factory.mktemp("report") / "out"
    return out, build_report(recorded_run.path, out, reference="fig4")


def test_the_files_are_written_and_the_pngs_are_valid(report) -> None:
    out, summary = report
    assert summary.figures == ["trajectory.png", "error-d1.png", "error-d2.png"]
    assert_png(out / "trajectory.png", trajectory_size_in(3))
    for name in ("error-d1.png", "error-d2.png"):
        assert_png(out / name, ERROR_SIZE_IN)
    assert (out / "index.html").is_file() and (out / "summary.json").is_file()


def test_the_summary_numbers_are_the_ones_generated(report, recorded_run) -> None:
    _, summary = report
    assert [s.drone for s in summary.slaves] == ["d1", "d2"]
    for drone, expected in recorded_run.expected.items():
        slave = summary.slave(drone)
        got = {**slave.model_dump(exclude={"metrics"}), **slave.metrics.model_dump()}
        for name, value in expected.items():
            if isinstance(value, float):
                assert got[name] == pytest.approx(value, abs=1e-6), (drone, name)
            else:
                assert got[name] == value, (drone, name)
        assert slave.tolerances_from == "assignment"
        assert slave.position_tolerance_m == 0.1  # revision 2's Δ, not revision 1's 0.3
        assert slave.metrics.converged
    assert summary.bodies == ["d1", "d2", "d9", "pointer"]
    assert summary.t0_ns == 1_700_000_000_000_000_000 - 1_000_000_000
    assert summary.duration_s == pytest.approx(7.5)
    assert summary.reference is not None and summary.reference.time_to_converge_s == 6.0


def test_summary_json_is_the_returned_summary(report) -> None:
    out, summary = report
    on_disk = ReportSummary.model_validate_json((out / "summary.json").read_text())
    assert on_disk == summary
    raw = json.loads((out / "summary.json").read_text())
    assert raw["slaves"][0]["metrics"]["time_to_converge_s"] == pytest.approx(2.3)


def test_the_page_shows_every_figure_and_a_table_per_slave(report) -> None:
    out, _ = report
    page = parse((out / "index.html").read_text(encoding="utf-8"))
    assert page.images == ["trajectory.png", "error-d1.png", "error-d2.png"]
    assert all((out / src).is_file() for src in page.images)
    assert set(page.tables) == {"table-d1", "table-d2"}
    for drone, expected in (("d1", "2.30 s"), ("d2", "3.80 s")):
        rows = {row[0]: row[1:] for row in page.tables[f"table-{drone}"]}
        assert rows[""] == ["this run", "paper"]
        ours, paper = rows["Time to converge (|T| ≤ Δ and |θ| ≤ δ)"]
        assert ours == expected and paper == "6.00 s"
        assert rows["Initial |T|"][1] == "1.00 m"  # the paper's Fig. 4
    d2 = {row[0]: row[1] for row in page.tables["table-d2"]}
    assert d2["Time in failsafe"] == "0.50 s (1 episode; hover 0.50 s, landing 0.00 s)"
    assert d2["Overshoot"] == "0.000 m"
    assert "http" not in (out / "index.html").read_text().replace("http-equiv", "")


def test_fig5_sets_translation_and_yaw_times_beside_the_run(recorded_run, tmp_path: Path) -> None:
    summary = build_report(recorded_run.path, tmp_path / "r", reference="fig5")
    page = parse(render_html(summary))
    rows = {row[0]: row[1:] for row in page.tables["table-d1"]}
    assert rows["Translation converged (|T| ≤ Δ)"] == ["2.30 s", "4.00 s"]
    assert rows["Yaw converged (|θ| ≤ δ)"] == ["1.30 s", "6.00 s"]
    assert rows["Time to converge (|T| ≤ Δ and |θ| ≤ δ)"] == ["2.30 s", "—"]


def test_without_a_reference_there_is_no_paper_column(recorded_run, tmp_path: Path) -> None:
    summary = build_report(recorded_run.path, tmp_path / "r")
    assert summary.reference is None
    page = parse((tmp_path / "r" / "index.html").read_text(encoding="utf-8"))
    assert page.tables["table-d1"][0] == ["", "this run"]


def test_a_hold_window_and_a_steady_window_are_passed_through(recorded_run, tmp_path) -> None:
    summary = build_report(recorded_run.path, tmp_path / "r", hold_s=0.5, steady_window_s=1.0)
    d1 = summary.slave("d1").metrics
    assert d1.hold_s == 0.5 and d1.steady_window_s == 1.0
    assert d1.time_to_converge_s == pytest.approx(2.3)
    with pytest.raises(ValueError, match="unknown paper reference"):
        build_report(recorded_run.path, tmp_path / "x", reference="fig9")
    with pytest.raises(ValueError, match="steady window"):
        build_report(recorded_run.path, tmp_path / "x", steady_window_s=0.0)
    assert not (tmp_path / "x").exists()


def test_the_flight_keeps_tracked_poses_and_prefers_them_to_the_truth(recorded_run) -> None:
    flight = load_flight(recorded_run.path)
    d1 = flight.bodies["d1"]
    assert d1.source == "pose"
    assert float(np.max(np.abs(d1.position))) < 5.0  # neither the stale pose nor the truth
    assert flight.bodies["d9"].source == "truth" and flight.bodies["d9"].segment is None
    assert len(flight.assignments["d1"]) == 3
    assert flight.slaves == ["d1", "d2"]


def test_statuses_without_an_assignment_use_the_default_tolerances(tmp_path: Path) -> None:
    from shared.keys import Keys
    from shared.models import FormationStatus

    path = tmp_path / "late.mcap"
    t0 = 1_700_000_000_000_000_000
    with FlightRecorder(path, fsync=False) as rec:
        for i in range(30):
            d = max(1.0 - 0.12 * i, 0.04)  # 0.16 m at i = 7, 0.04 m at 8
            message = FormationStatus(
                drone="d3",
                stamp_ns=t0,
                revision=4,
                state="tracking",
                translation=(d, 0, 0),
                distance_m=d,
                theta=0.0,
            )
            rec.write(
                Keys().formation_status("d3"),
                message.model_dump_json().encode(),
                t0 + i * 100_000_000,
            )
    summary = build_report(path, tmp_path / "r")
    d3 = summary.slave("d3")
    assert d3.tolerances_from == "default" and d3.master is None and d3.revision == 4
    assert (d3.position_tolerance_m, d3.yaw_tolerance_deg) == (0.1, 3.0)
    assert d3.metrics.time_to_converge_s == pytest.approx(0.8)
    assert (tmp_path / "r" / "trajectory.png").is_file()  # drawn, with no poses
    assert "FormationSpec defaults" in (tmp_path / "r" / "index.html").read_text()


def test_a_recording_with_nothing_to_report_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    with FlightRecorder(path, fsync=False):
        pass
    with pytest.raises(EmptyRecordingError, match=f"no body pose.* in {path}$") as info:
        build_report(path, tmp_path / "r")
    assert isinstance(info.value, WingmanError) and info.value.sources == [str(path)]
    with pytest.raises(FileNotFoundError):
        build_report(tmp_path / "missing.mcap", tmp_path / "r")
