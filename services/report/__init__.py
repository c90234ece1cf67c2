"""``wingman report``: figures, a page and numbers from a flight recording.

Cut by concept:

- :mod:`services.report.flight` — the recording read into time series (poses,
  statuses, assignments, the simulator's truth).
- :mod:`services.report.episode` — which statuses of a slave are measured, and
  from when (its last assignment).
- :mod:`services.report.metrics` — the numbers, pure: time to converge,
  overshoot, steady error, time in failsafe (definitions in its docstring).
- :mod:`services.report.figures` — matplotlib figures after the paper's Figs. 4(c)
  and 4(d).
- :mod:`services.report.html` — the one self-contained page.
- :mod:`services.report.reference` — the paper's own numbers (Figs. 4 and 5).
- :mod:`services.report.summary` — :class:`ReportSummary`, also ``summary.json``.
- :mod:`services.report.build` — :func:`build_report`, all of the above in order.
- :mod:`services.report.main` — the command.
"""

from services.report.build import EmptyRecordingError, build_report
from services.report.reference import PAPER_REFERENCES, PaperReference, paper_reference
from services.report.summary import ReportSummary, SlaveReport

__all__ = [
    "PAPER_REFERENCES",
    "EmptyRecordingError",
    "PaperReference",
    "ReportSummary",
    "SlaveReport",
    "build_report",
    "paper_reference",
]
