"""Plain-text rendering for the client roles."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Columns padded to their widest cell."""
    widths = [len(h) for h in headers]
    for row in rows:
        widths = [max(w, len(c)) for w, c in zip(widths, row, strict=True)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True)).rstrip()]
    lines += [
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows
    ]
    return "\n".join(lines)


def age(seconds: float | None) -> str:
    """'0.03 s', '12 s', '-' for none."""
    if seconds is None:
        return "-"
    return f"{seconds:.2f} s" if seconds < 10 else f"{seconds:.0f} s"


def tree(nodes: Sequence[dict[str, Any]], indent: str = "") -> list[str]:
    """The formation graph's roots, one line per body, slaves indented under masters."""
    lines: list[str] = []
    for node in nodes:
        if node.get("side") is None:
            lines.append(f"{indent}{node['body']}")
        else:
            lines.append(
                f"{indent}{node['body']}  {node['side']} {node['shape']}  r{node['revision']}"
            )
        lines += tree(node.get("slaves", []), indent + "    ")
    return lines
