"""``make bench`` = ``python -m bench``: run every benchmark module's ``main(ARGS)`` in turn.

With no ARGS each module runs with ``--write``, so that it rewrites its own section
of docs/benchmarks.md with the numbers it measured, the command and the machine.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path

import bench


def main(argv: list[str]) -> int:
    argv = argv or ["--write"]
    status = 0
    for info in sorted(
        pkgutil.iter_modules([str(Path(bench.__file__).parent)]), key=lambda m: m.name
    ):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"bench.{info.name}")
        if not hasattr(module, "main"):  # a helper module, not a benchmark
            continue
        print(f"## {info.name}", flush=True)
        status |= int(module.main(argv) or 0)
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
