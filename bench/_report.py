"""Helpers of the benchmarks: the machine they ran on, their sections of docs/benchmarks.md."""

from __future__ import annotations

import re
import time
from pathlib import Path

from shared.host import describe_machine

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks.md"


def machine() -> str:
    """This machine, in one line (see :func:`shared.host.describe_machine`)."""
    return describe_machine()


def write_section(title: str, command: str, where: str, body: str) -> None:
    """Replace (or append) the section ``title`` (a ``## `` heading) of docs/benchmarks.md."""
    section = f"{title}\n\n`{command}` ({time.strftime('%Y-%m-%d')}; {where}).\n\n{body.strip()}\n"
    text = DOC.read_text() if DOC.exists() else "# Benchmarks\n\nOne section per benchmark.\n"
    pattern = re.compile(rf"^{re.escape(title)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _m: section + "\n", text)
    else:
        text = text.rstrip() + "\n\n" + section
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(text.rstrip() + "\n")


def percentile(values: list[float], q: float) -> float:
    """The q-th percentile (0-100) by nearest rank."""
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))
    return ordered[k]
