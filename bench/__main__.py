"""Run every benchmark and write docs/benchmarks.md.

    python -m bench                # all of them
    python -m bench mocap_ingest   # some of them
"""

from __future__ import annotations

import importlib
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The benchmarks, in the order they are written to the report.
BENCHMARKS = ("mocap_ingest", "latency", "convergence")


def machine() -> str:
    """One line naming this machine: CPU model, cores, memory, Python."""
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kib = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kib / 2**20:.0f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores{mem}, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}"
    )


def main(argv: list[str]) -> int:
    names = argv or [n for n in BENCHMARKS if (ROOT / "bench" / f"{n}.py").exists()]
    sections = []
    for name in names:
        print(f"== bench.{name}", flush=True)
        module = importlib.import_module(f"bench.{name}")
        started = time.monotonic()
        section = module.main()
        print(section, flush=True)
        sections.append(f"{section.rstrip()}\n\n_Took {time.monotonic() - started:.0f} s._\n")
    report = (
        "# Benchmarks\n\n"
        "Written by `make bench` (`python -m bench`); every number below was measured "
        "by that run, none typed by hand.\n\n"
        f"- Command: `python -m bench {' '.join(argv)}`".rstrip() + "\n"
        f"- Machine: {machine()}\n"
        f"- Date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}\n\n"
        + "\n".join(sections)
    )
    (ROOT / "docs" / "benchmarks.md").write_text(report)
    print(f"wrote {ROOT / 'docs' / 'benchmarks.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
