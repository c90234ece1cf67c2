"""``python -m bench [ARGS]``: run every benchmark module's ``main(ARGS)`` in turn."""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path

import bench


def main(argv: list[str]) -> int:
    status = 0
    for info in sorted(
        pkgutil.iter_modules([str(Path(bench.__file__).parent)]), key=lambda m: m.name
    ):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"bench.{info.name}")
        print(f"## {info.name}", flush=True)
        status |= int(module.main(argv) or 0)
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
