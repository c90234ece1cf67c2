"""Convergence of both laws in the paper's two trials, flown end to end on the simulated fleet.

``python -m bench.experiments [--repeats N] [--short] [-o DIR] [--write]`` runs
``wingman experiment paper-fig4`` and ``paper-fig5`` (each: the ``paper`` law at
6 Hz, then the ``default`` law at the fleet's 30 Hz; motion capture at 60 Hz),
N times each, through :func:`services.experiment.runner.run_once`: every
process of the graph (``wingman up --sim``), real UDP, NatNet and Zenoh, each
run recorded and reported by ``wingman report``. Unlike ``bench.convergence``
(offline, the plant's truth), the numbers here are the reports', from the
formation statuses the controllers published.

With ``--write`` it rewrites its own section of ``docs/benchmarks.md`` with the
command, the machine and the numbers beside the paper's. Exit status 0 when
every run completed and every default-law run converged.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

from services.experiment.results import COLUMNS, outcome, paper_row, slave_row
from services.experiment.runner import RunRecord, run_once
from services.experiment.scenarios import scenario
from services.report.reference import paper_reference
from shared.host import describe_machine

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks.md"
SECTION = "## Experiments (the paper's trials, end to end)"
EXPERIMENTS = ("paper-fig4", "paper-fig5")


def markdown_rows(name: str, runs: list[RunRecord]) -> list[str]:
    """The paper's row, then one row per run (the run's number after the law)."""
    ref = paper_reference(scenario(name).reference)
    rows: list[list[str]] = []
    if ref is not None:
        rows.append([name, *paper_row(ref)])
    counts: dict[str, int] = {}
    for run in runs:
        counts[run.law] = counts.get(run.law, 0) + 1
        label = f"{run.law} #{counts[run.law]}"
        if run.status != "completed":
            rows.append([name, label, f"{run.mocap_hz:g}", f"{run.control_hz:g}", "FAILED"])
            rows[-1] += [""] * (len(COLUMNS) + 1 - len(rows[-1]))
            continue
        for slave in run.slaves:
            rows.append([name, label, *slave_row(run, slave)[1:]])
    return ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]


def table(results: dict[str, list[RunRecord]]) -> str:
    """Every experiment's rows under one header."""
    header = ["trial", *COLUMNS]
    lines = [
        "| " + " | ".join(c.replace("|", "\\|") for c in header) + " |",
        "|" + "---|" * len(header),
    ]
    for name, runs in results.items():
        lines += markdown_rows(name, runs)
    return "\n".join(lines)


def write_doc(text: str, command: str, where: str, wall_s: float) -> None:
    """Replace (or append) this benchmark's section of ``docs/benchmarks.md``."""
    section = (
        f"{SECTION}\n\n"
        f"`{command}` ({time.strftime('%Y-%m-%d')}; {where}; {wall_s:.0f} s in all).\n\n"
        "Each run is `wingman experiment` on the simulated fleet: `wingman up --sim` starts "
        "the router, the simulator, mocap (NatNet at 60 Hz), a gateway and a controller, the "
        "API and the recorder; the drone takes off and hovers in its place, the pointer is "
        "brought 1.0 m toward it (Fig. 4) or moved 1.5 m away (Fig. 5), and the formation "
        "(Lp = Lq = 0.5 m, L = 2.0 m, Δ = 0.1 m, δ = 3°) is assigned at t = 0 with the drone "
        "10° off in yaw and 0.1 m low. The paper law runs at the paper's 6 Hz, the default "
        "law at the fleet's 30 Hz (its design rate). Numbers are the run's report's, from the "
        "published formation statuses (mocap, not truth), in s from t = 0: *reached* = first "
        "|T| ≤ Δ and |θ| ≤ δ together (the paper's stop condition, what its 6 s and 4 s / 6 s "
        "count), *T* and *θ* one band each; *settled* = in band from then to the end of the "
        "flight (— = not in band at the end); *overshoot* past the goal; *steady* = mean |T| "
        "over the last 2 s; *failsafe* = time hovering on a stale pose (motion-capture gaps "
        "over 200 ms, which a loaded machine produces). Hz: configured (measured from the "
        "recording over the episode: the slave's poses, its controller's commands). The "
        "paper's rows are its own numbers (Sec. III): it does not give overshoot or steady "
        "error, and in Fig. 4 it turned the drone alone for its first 4 s.\n\n"
        f"{text}\n"
    )
    content = DOC.read_text() if DOC.exists() else "# Benchmarks\n\nOne section per benchmark.\n"
    pattern = re.compile(rf"^{re.escape(SECTION)}\n.*?(?=^## |\Z)", re.S | re.M)
    content = (
        pattern.sub(lambda _m: section + "\n", content)
        if pattern.search(content)
        else content.rstrip() + "\n\n" + section
    )
    DOC.write_text(content.rstrip() + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.experiments", description=__doc__)
    parser.add_argument("--repeats", type=int, default=1, help="runs of each law (default 1)")
    parser.add_argument("--short", action="store_true", help="the experiments' short durations")
    parser.add_argument("-o", "--output", type=Path, help="keep the runs here (default: a tmp dir)")
    parser.add_argument("--write", action="store_true", help=f"write the table to {DOC}")
    args = parser.parse_args(argv)
    began = time.monotonic()
    results: dict[str, list[RunRecord]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-experiments-") as tmp:
        out = args.output or Path(tmp)
        for name in EXPERIMENTS:
            s = scenario(name)
            duration = s.duration(args.short)
            results[name] = []
            for k in range(1, args.repeats + 1):
                for law in s.laws:
                    print(f"{name} [{law}] #{k}: {duration:g} s", file=sys.stderr, flush=True)
                    results[name].append(
                        run_once(s, law, out / name / f"{law}-{k}", duration_s=duration)
                    )
        where = describe_machine()
    text = table(results)
    print(text)
    print(f"machine: {where}", file=sys.stderr)
    if args.write:
        shown = " ".join(
            [f"--repeats {args.repeats}"] * (args.repeats != 1) + ["--short"] * args.short
        )
        command = f"python -m bench.experiments {shown} --write".replace("  ", " ")
        write_doc(text, command, where, time.monotonic() - began)
    return 0 if all(outcome(runs) for runs in results.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
