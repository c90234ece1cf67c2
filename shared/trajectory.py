"""Pose trajectories on disk: TUM text files and CSV, in the Wingman world frame.

Two formats, both with times in seconds and poses in the world frame (z up, m):

* TUM (``.tum``, ``.txt``): one body per file, one pose a line,
  ``t x y z qx qy qz qw``, blank lines and ``#`` comments ignored.
* CSV (``.csv``): a header naming at least ``t,x,y,z`` and the orientation,
  either ``qx,qy,qz,qw`` or ``yaw_deg`` (a level body's heading, degrees CCW
  from world x: the easy one to write by hand), and optionally ``body``; many
  bodies may share one file, its columns in any order.

The simulator's pointer follows such files, and ``wingman mocap --source replay``
republishes them. A file that does not parse raises :class:`ConfigError` naming
the line.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shared.errors import ConfigError

CSV_COLUMNS = ("t", "body", "x", "y", "z", "qx", "qy", "qz", "qw")


@dataclass(frozen=True)
class PoseSample:
    """One body's pose at one time: t in s, position in m, quaternion (x, y, z, w)."""

    t: float
    body: str
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]


def _floats(values: Sequence[str], path: Path, line: int) -> list[float]:
    try:
        out = [float(v) for v in values]
    except ValueError as err:
        raise ConfigError(str(path), [("<row>", line, f"not a number: {err}")]) from None
    if not all(math.isfinite(v) for v in out):
        raise ConfigError(str(path), [("<row>", line, "NaN or infinity")])
    return out


def _sample(t: float, body: str, v: Sequence[float], path: Path, line: int) -> PoseSample:
    q = np.asarray(v[3:7], dtype=float)
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise ConfigError(str(path), [("<row>", line, "zero quaternion")])
    q = q / norm
    return PoseSample(
        t=t,
        body=body,
        position=(v[0], v[1], v[2]),
        quaternion=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
    )


def read_tum(path: str | Path, body: str) -> list[PoseSample]:
    """Read a TUM file as the poses of ``body``."""
    path = Path(path)
    out: list[PoseSample] = []
    for number, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        fields = text.replace(",", " ").split()
        if len(fields) != 8:
            raise ConfigError(
                str(path), [("<row>", number, f"expected 't x y z qx qy qz qw', got {len(fields)}")]
            )
        values = _floats(fields, path, number)
        out.append(_sample(values[0], body, values[1:], path, number))
    return _sorted(out, path)


def read_csv(path: str | Path, body: str | None = None) -> list[PoseSample]:
    """Read a CSV file; rows without a ``body`` column belong to ``body``."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        header = [h.strip() for h in (reader.fieldnames or [])]
        by_yaw = "yaw_deg" in header and not {"qx", "qy", "qz", "qw"} & set(header)
        wanted = ("t", "x", "y", "z", "yaw_deg") if by_yaw else CSV_COLUMNS
        missing = [c for c in wanted if c != "body" and c not in header]
        if missing:
            raise ConfigError(
                str(path),
                [("<header>", 1, f"missing columns {missing} (t,x,y,z; qx,qy,qz,qw or yaw_deg)")],
            )
        if "body" not in header and body is None:
            raise ConfigError(str(path), [("<header>", 1, "no 'body' column and no body given")])
        out: list[PoseSample] = []
        for row in reader:
            row = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
            number = reader.line_num
            if by_yaw:
                t, x, y, z, yaw_deg = _floats(
                    [row[c] for c in ("t", "x", "y", "z", "yaw_deg")], path, number
                )
                half = math.radians(yaw_deg) / 2.0
                values = [t, x, y, z, 0.0, 0.0, math.sin(half), math.cos(half)]
            else:
                values = _floats(
                    [row[c] for c in ("t", "x", "y", "z", "qx", "qy", "qz", "qw")], path, number
                )
            name = row.get("body") or body
            if not name:
                raise ConfigError(str(path), [("body", number, "empty body")])
            out.append(_sample(values[0], name, values[1:], path, number))
    return _sorted(out, path)


def read_trajectory(path: str | Path, body: str | None = None) -> list[PoseSample]:
    """Read a TUM or CSV file by its suffix; a TUM file's body defaults to its stem."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return read_csv(path, body)
    return read_tum(path, body or path.stem)


def _sorted(samples: list[PoseSample], path: Path) -> list[PoseSample]:
    if not samples:
        raise ConfigError(str(path), [("<file>", None, "no poses")])
    return sorted(samples, key=lambda s: s.t)


def write_tum(path: str | Path, samples: Iterable[PoseSample]) -> None:
    """Write one body's samples as TUM (the body names are not kept)."""
    lines = ["# t x y z qx qy qz qw (world frame, z up, m)"]
    for s in samples:
        lines.append(" ".join(repr(float(v)) for v in (s.t, *s.position, *s.quaternion)))
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_csv(path: str | Path, samples: Iterable[PoseSample]) -> None:
    """Write samples of any bodies as CSV."""
    with Path(path).open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for s in samples:
            w.writerow([repr(s.t), s.body, *map(repr, s.position), *map(repr, s.quaternion)])


class Track:
    """One body's trajectory, sampled at any time: linear in position, slerp in rotation.

    Before the first sample it holds the first pose, after the last the last.
    """

    def __init__(self, samples: Sequence[PoseSample]) -> None:
        if not samples:
            raise ValueError("a track needs at least one sample")
        self.t = np.array([s.t for s in samples], dtype=float)
        self.p = np.array([s.position for s in samples], dtype=float)
        q = np.array([s.quaternion for s in samples], dtype=float)
        # Keep consecutive quaternions in one hemisphere so interpolation takes the short way.
        for i in range(1, len(q)):
            if float(np.dot(q[i - 1], q[i])) < 0:
                q[i] = -q[i]
        self.q = q

    @property
    def duration(self) -> float:
        """Seconds from the first sample to the last."""
        return float(self.t[-1] - self.t[0])

    def pose_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and quaternion (x, y, z, w) at time ``t`` (file time, s)."""
        if t <= self.t[0] or len(self.t) == 1:
            return self.p[0].copy(), self.q[0].copy()
        if t >= self.t[-1]:
            return self.p[-1].copy(), self.q[-1].copy()
        i = int(np.searchsorted(self.t, t, side="right")) - 1
        span = self.t[i + 1] - self.t[i]
        a = 0.0 if span <= 0 else (t - self.t[i]) / span
        p = self.p[i] + a * (self.p[i + 1] - self.p[i])
        return p, slerp(self.q[i], self.q[i + 1], a)


def slerp(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    """Spherical interpolation between unit quaternions (x, y, z, w)."""
    dot = float(np.clip(np.dot(q0, q1), -1.0, 1.0))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + a * (q1 - q0)
        unit: np.ndarray = q / np.linalg.norm(q)
        return unit
    theta = math.acos(dot)
    s = math.sin(theta)
    return (math.sin((1 - a) * theta) / s) * q0 + (math.sin(a * theta) / s) * q1
