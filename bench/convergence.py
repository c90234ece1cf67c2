"""Convergence of the control laws on the simulator's airframe model, offline.

``python -m bench.convergence`` flies, for the ``paper`` and the ``default``
law: the paper's two trials (|T| = 1.0 m with the master come closer, 1.5 m
with it gone away; Lp = Lq = 0.5 m, L = 2.0 m, Δ = 0.1 m, δ = 3°, the slave
10° off in yaw and 0.1 m in height), a master moving at 0.5 m/s, and a chain of
five slaves behind a master swinging at up to 0.5 m/s. Mocap at 100 Hz with
0.5 mm of marker noise and 0.5 ms of stamp jitter; commands at the fleet's
control rate (30 Hz). Every number comes from the plant's truth.
"""

from __future__ import annotations

import math
import sys

from bench.offline import line, paper_spec, paper_start, run, still
from shared.fleet import SimDynamicsConfig

NOISE = {"noise_m": 0.0005, "jitter_ms": 0.5}


def _sine(speed: float = 0.5, period_s: float = 8.0):
    w = 2 * math.pi / period_s
    amp = speed / w
    return lambda t: ((amp * math.sin(w * t), 0.0, 1.0), 0.0)


def _fmt(x: float | None, unit: str = "s") -> str:
    return "never" if x is None else f"{x:.2f} {unit}"


def trials(seeds: range = range(5)) -> list[str]:
    rows = []
    for law in ("paper", "default"):
        for which in ("approach", "away"):
            times: list[float | None] = []
            overs: list[float] = []
            for seed in seeds:
                (s,) = run(
                    [paper_spec(law)], [paper_start(which)], still(), 12.0, seed=seed, **NOISE
                )
                times.append(s.trace.converged_at())
                overs.append(s.trace.overshoot())
            worst = None if any(t is None for t in times) else max(times)  # type: ignore[type-var]
            ok = [t for t in times if t is not None]
            median = sorted(ok)[len(ok) // 2] if ok else None
            rows.append(
                f"| {law} | {which} (\\|T\\| = {1.0 if which == 'approach' else 1.5} m) | "
                f"{_fmt(median)} | {_fmt(worst)} | {max(overs):.3f} m |"
            )
    return rows


def model_error() -> list[str]:
    rows = []
    cases = {
        "dead time 130 ms": ({"dead_time_ms": 130.0}, (0.0, 0.0)),
        "tilt 0.18 rad, drag 1.4 s": ({"euler_angle_max_rad": 0.18, "drag_tau_s": 1.4}, (0, 0)),
        "tilt 0.24 rad, drag 2.2 s": ({"euler_angle_max_rad": 0.24, "drag_tau_s": 2.2}, (0, 0)),
        "move bias 0.1 m/s²": ({}, (0.1, -0.1)),
    }
    for name, (changes, bias) in cases.items():
        cells = []
        dynamics = SimDynamicsConfig(**changes)
        for which in ("approach", "away"):
            (s,) = run(
                [paper_spec("default")],
                [paper_start(which)],
                still(),
                10.0,
                dynamics=dynamics,
                move_bias_mps2=bias,
            )
            cells.append(f"{_fmt(s.trace.converged_at())}, {s.trace.overshoot():.3f} m")
        rows.append(f"| {name} | {cells[0]} | {cells[1]} |")
    return rows


def moving() -> list[str]:
    rows = []
    for law in ("paper", "default"):
        (s,) = run(
            [paper_spec(law)],
            [((0.0, 2.0, 1.0), -math.pi / 2)],
            line((0.5, 0.0, 0.0), after_s=1.0),
            14.0,
            **NOISE,
        )
        rows.append(
            f"| {law} | {s.trace.mean_distance_after(6.0):.3f} m | "
            f"{s.trace.max_distance_after(6.0):.3f} m |"
        )
    return rows


def chain(n: int = 5) -> list[str]:
    starts = [((0.0, 2.0 * (k + 1), 1.0), -math.pi / 2) for k in range(n)]
    slaves = run([paper_spec("default")] * n, starts, _sine(), 24.0, seed=3, **NOISE)
    return [
        f"| {k + 1} | {s.trace.mean_distance_after(12.0):.3f} m | "
        f"{s.trace.max_distance_after(12.0):.3f} m |"
        for k, s in enumerate(slaves)
    ]


def main() -> str:
    """Run every case; return the markdown section."""
    out = [
        "## Convergence (offline, the simulator's airframe model)",
        "",
        "`python -m bench.convergence` flies each law through the paper's two trials "
        "(the slave also 10° off in yaw and 0.1 m in height), behind a master moving "
        "at 0.5 m/s, and (default law) in a chain of five; mocap at 100 Hz with 0.5 mm "
        "marker noise and 0.5 ms stamp jitter, commands at 30 Hz, every number from "
        "the plant's truth.",
        "",
        "Converged = \\|T\\| ≤ 0.1 m and \\|θ\\| ≤ 3° reached and held to the end of the run; "
        "overshoot = farthest past the goal along the initial error, until 1 s after "
        "the law first hovers. Five seeds each.",
        "",
        "| law | trial | converged (median) | converged (worst) | overshoot (worst) |",
        "|---|---|---|---|---|",
        *trials(),
        "",
        "The default law against a plant that is not its model (converged, overshoot):",
        "",
        "| plant | approach | away |",
        "|---|---|---|",
        *model_error(),
        "",
        "Following a master at 0.5 m/s (\\|T\\| from 5 s after it set off):",
        "",
        "| law | mean | max |",
        "|---|---|---|",
        *moving(),
        "",
        "A chain of five behind a master swinging at up to 0.5 m/s (period 8 s), "
        "default law, \\|T\\| of each slave to its own master from 12 s on:",
        "",
        "| slave | mean | max |",
        "|---|---|---|",
        *chain(),
    ]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    sys.stdout.write(main())
