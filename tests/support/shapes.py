"""The formation's quadrilateral checked from first principles, on true segments.

Independent of :mod:`shared.geometry`: from the master's O -> p and the slave's
q1 -> q2 (truth), check the four points form the shape the spec names, on its
side, at its distance (the paper, Sec. II: O, p, p2, p1 a rectangle; a square
when L = Lp = Lq; an isosceles trapezoid when Lq != Lp).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from shared.models import FormationSpec


def _unit(v: np.ndarray) -> np.ndarray:
    return v / float(np.linalg.norm(v))


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def shape_problems(
    master: npt.ArrayLike,
    slave: npt.ArrayLike,
    spec: FormationSpec,
    tol_m: float = 0.13,
    tol_deg: float = 4.0,
) -> list[str]:
    """What is wrong with the formation O, p, q2, q1 (empty: it is the spec's shape).

    Args:
        master: O -> p, shape (2, 3), m (true, so |p - O| is the master's span).
        slave: q1 -> q2, shape (2, 3), m.
        spec: the formation asked for.
        tol_m: tolerance on every length and offset, m.
        tol_deg: tolerance on every angle, deg.
    """
    m = np.asarray(master, dtype=float)
    s = np.asarray(slave, dtype=float)
    o, p, q1, q2 = m[0, :2], m[1, :2], s[0, :2], s[1, :2]
    d = _unit(p - o)
    sign = 1.0 if spec.side == "left" else -1.0
    big_l, lp, lq = spec.length_m, spec.master_span_m, spec.slave_length_m
    problems: list[str] = []

    def near(what: str, got: float, want: float, tol: float = tol_m) -> None:
        if abs(got - want) > tol:
            problems.append(f"{what}: {got:.3f}, want {want:.3f} ± {tol}")

    # The slave's segment: parallel to O -> p, of its span, on the spec's side at L.
    e = q2 - q1
    angle = math.degrees(math.atan2(_cross(d, e), float(np.dot(d, e))))
    near("angle of q1->q2 to O->p (deg)", angle, 0.0, tol_deg)
    near("|q1 q2|", float(np.linalg.norm(e)), lq)
    mid_m, mid_s = (o + p) / 2, (q1 + q2) / 2
    near(
        "signed distance of the slave from the master's line",
        sign * _cross(d, mid_s - mid_m),
        big_l,
    )
    near("offset along the master's heading", float(np.dot(mid_s - mid_m, d)), 0.0)
    # The legs O -> q1 and p -> q2 (the master's span is Lp).
    near("|O p|", float(np.linalg.norm(p - o)), lp, 0.01)
    leg = math.hypot(big_l, (lq - lp) / 2)
    near("|O q1|", float(np.linalg.norm(q1 - o)), leg)
    near("|p q2|", float(np.linalg.norm(q2 - p)), leg)
    if spec.shape in ("rectangle", "square"):
        near("(q1 - O)·d: leg O q1 square to O p", float(np.dot(q1 - o, d)), 0.0)
        near("(q2 - p)·d: leg p q2 square to O p", float(np.dot(q2 - p, d)), 0.0)
    if spec.shape == "square":
        near("L = Lp", big_l, lp, 1e-6)
        near("|O q1| = |O p|", float(np.linalg.norm(q1 - o)), float(np.linalg.norm(p - o)))
    if spec.shape == "trapezoid" and abs(lq - lp) < 0.05:
        problems.append(f"a trapezoid needs Lq != Lp, got {lq} and {lp}")
    # Height: the goal is at the master's height plus the offset.
    near(
        "height of the slave", float(s[:, 2].mean()), float(m[:, 2].mean()) + spec.altitude_offset_m
    )
    return problems
