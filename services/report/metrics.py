r"""How well one slave took and held its place: the report's numbers.

Pure: numpy arrays in, numbers out; no I/O, no clock. The input is one slave's
*episode*: its FormationStatus samples from the assignment in force onwards,
with times in seconds since the episode start (the assignment), as
:class:`ErrorSeries`.

Definitions
-----------
Let sample *i* be at time ``t_i`` (s since the episode start), with ``|T_i|``
(m), ``θ_i`` (rad) and the controller's state ``s_i``. Δ and δ are the
assignment's ``position_tolerance_m`` and ``yaw_tolerance_deg``.

*Active*: ``s_i`` is ``tracking`` or ``holding``. In the other states (``idle``,
``failsafe_hover``, ``landing``) T and θ are not being flown, and may be stale.

*In band*: active and ``|T_i| ≤ Δ`` and ``|θ_i| ≤ δ`` (the paper's stop
condition). The translation band drops the θ test, the yaw band the |T| test.
The controller's own ``converged`` flag is not used: the report recomputes it
from the numbers, so that it checks the controller rather than repeats it.

*Flight*: the episode's samples taken while the drone was in flight
(``airborne``: from its telemetry, see ``services/report/flight.py``; every
sample when the recording has none), without their trailing run of ``idle``
or ``landing`` samples. Time on the ground, before the take-off or after the
landing, is not flight; landing at the end of a run, or the controller going
idle once it is over, ends the flight; neither undoes a convergence. A
trailing ``failsafe_hover`` is kept (the flight ended in a failure). Every
number below but the time in failsafe is over the flight.

*Time to converge*: the settling time of the band, sample-exact. With no hold
window (the default) it is the time ``t_a`` of the first sample of the final
run of in-band samples of the flight, provided the flight's last sample is in
band: from ``t_a`` on, every sample is in band. None if the last sample is not
in band (it never settled). With a hold window ``H``, it is the ``t_a`` of the
first run of consecutive in-band samples ``a..b`` with ``t_b - t_a ≥ H``; use
it for runs where the master moves on after the formation has formed. The
translation and yaw times are the same on the translation and yaw bands (the
paper's Fig. 5 gives them separately: 4 s and about 6 s).

*Overshoot* (translation): how far the slave went past its goal, along the
direction it first approached it from. With ``û = T_0 / |T_0|`` at the first
active sample (T points from the slave to the goal), the slave is past the goal
when ``-T·û > 0``. Overshoot is ``max(0, max(-T_j·û))`` over the active flight
samples from the first one with ``|T| ≤ Δ`` on; 0 when it never passes the goal,
None if it never comes within Δ or ``|T_0|`` is 0. For a straight approach
this is the step-response overshoot of the distance to the goal, in metres.

*Yaw overshoot*: the same for θ, in degrees: ``max(0, max(-sign(θ_0)·θ_j))``
over the active flight samples from the first with ``|θ| ≤ δ`` on.

*Steady error*: the mean and the RMS of ``|T|``, and the mean of ``|θ|`` (deg),
over the active flight samples in the last ``W`` seconds of the flight
(``t ≥ t_end - W``, ``t_end`` the flight's last sample); sample means, the
status rate being steady.

*Time in failsafe*: the time spent in ``failsafe_hover`` or ``landing``, over
the whole episode, each sample's state holding until the next sample (the last
sample holds until ``end_s``, by default its own time, so it adds nothing);
an *episode* of failsafe is a maximal run of such samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from shared.geometry import FloatArray

BoolArray = npt.NDArray[np.bool_]

#: States in which the controller flies T and θ.
ACTIVE_STATES = frozenset({"tracking", "holding"})
#: States counted as time in failsafe.
FAILSAFE_STATES = frozenset({"failsafe_hover", "landing"})
#: States that, at the end of an episode, end the flight.
END_STATES = frozenset({"idle", "landing"})
#: Default steady-error window, s.
DEFAULT_STEADY_WINDOW_S = 2.0
#: Slack on time comparisons, s (times come from integer ns).
_TIME_EPS_S = 1e-9


@dataclass(frozen=True)
class Tolerances:
    """Δ and δ, the band the slave must be in."""

    position_m: float
    yaw_deg: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.position_m) and self.position_m > 0):
            raise ValueError(f"position tolerance must be positive, got {self.position_m}")
        if not (math.isfinite(self.yaw_deg) and self.yaw_deg > 0):
            raise ValueError(f"yaw tolerance must be positive, got {self.yaw_deg}")

    @property
    def yaw_rad(self) -> float:
        """δ, rad."""
        return math.radians(self.yaw_deg)


@dataclass(frozen=True, eq=False)
class ErrorSeries:
    """One slave's formation error over an episode.

    Attributes:
        t_s: sample times, s since the episode start, non-decreasing, shape (n,).
        distance_m: |T|, m, shape (n,).
        theta: θ, rad, shape (n,).
        translation: T, m, world frame, shape (n, 3).
        states: the controller's state per sample.
        airborne: whether the drone was in flight at each sample, shape (n,).
    """

    t_s: FloatArray
    distance_m: FloatArray
    theta: FloatArray
    translation: FloatArray
    states: tuple[str, ...]
    airborne: BoolArray

    @classmethod
    def of(
        cls,
        t_s: npt.ArrayLike,
        distance_m: npt.ArrayLike,
        theta: npt.ArrayLike,
        translation: npt.ArrayLike | None = None,
        states: Sequence[str] | None = None,
        airborne: npt.ArrayLike | None = None,
    ) -> ErrorSeries:
        """A validated series; ``translation`` defaults to zeros, ``states`` to tracking,
        ``airborne`` to in flight throughout."""
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        n = t.shape[0]
        d = np.asarray(distance_m, dtype=np.float64).reshape(-1)
        th = np.asarray(theta, dtype=np.float64).reshape(-1)
        tr = (
            np.zeros((n, 3))
            if translation is None
            else np.asarray(translation, dtype=np.float64).reshape(-1, 3)
        )
        st = tuple(states) if states is not None else ("tracking",) * n
        air = (
            np.ones(n, dtype=bool)
            if airborne is None
            else np.asarray(airborne, dtype=bool).reshape(-1)
        )
        if not (d.shape[0] == th.shape[0] == tr.shape[0] == len(st) == air.shape[0] == n):
            raise ValueError("every field of a series needs one value per sample")
        for name, values in (("t_s", t), ("distance_m", d), ("theta", th), ("translation", tr)):
            if not np.all(np.isfinite(values)):
                raise ValueError(f"{name} has non-finite values")
        if n > 1 and np.any(np.diff(t) < 0):
            raise ValueError("t_s must be non-decreasing")
        return cls(t_s=t, distance_m=d, theta=th, translation=tr, states=st, airborne=air)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def active(self) -> BoolArray:
        """Per sample: whether the state is tracking or holding."""
        return np.array([s in ACTIVE_STATES for s in self.states], dtype=bool)


class Metrics(BaseModel):
    """The numbers of one slave's episode (see the module docstring for each)."""

    model_config = ConfigDict(frozen=True)

    samples: int = Field(description="status samples in the episode")
    flight_samples: int = Field(
        description="samples in flight, once the trailing idle/landing is cut"
    )
    flight_duration_s: float = Field(description="first to last flight sample, s")
    flight_end_s: float | None = Field(
        default=None, description="the last flight sample, s since the episode start"
    )
    initial_distance_m: float | None = Field(description="|T| at the first active sample, m")
    initial_theta_deg: float | None = Field(description="θ at the first active sample, deg")
    final_distance_m: float | None = Field(description="|T| at the last active sample, m")
    final_theta_deg: float | None = Field(description="θ at the last active sample, deg")
    converged: bool = Field(description="whether time_to_converge_s exists")
    time_to_converge_s: float | None = Field(description="|T| ≤ Δ and |θ| ≤ δ from then on, s")
    translation_converge_s: float | None = Field(description="|T| ≤ Δ from then on, s")
    yaw_converge_s: float | None = Field(description="|θ| ≤ δ from then on, s")
    hold_s: float | None = Field(description="the hold window, s; None: to the end")
    overshoot_m: float | None = Field(description="past the goal along the approach, m")
    yaw_overshoot_deg: float | None = Field(description="past θ = 0, deg")
    steady_window_s: float = Field(description="W, s")
    steady_error_mean_m: float | None = Field(description="mean |T| over the last W s, m")
    steady_error_rms_m: float | None = Field(description="RMS |T| over the last W s, m")
    steady_yaw_error_deg: float | None = Field(description="mean |θ| over the last W s, deg")
    failsafe_s: float = Field(description="time in failsafe_hover or landing, s")
    failsafe_hover_s: float = Field(description="time in failsafe_hover, s")
    landing_s: float = Field(description="time in landing, s")
    failsafe_episodes: int = Field(description="runs of failsafe_hover/landing samples")


def flight_length(states: Sequence[str]) -> int:
    """How many samples the flight has: the episode less its trailing idle/landing run."""
    n = len(states)
    while n > 0 and states[n - 1] in END_STATES:
        n -= 1
    return n


def flight_samples(series: ErrorSeries) -> npt.NDArray[np.intp]:
    """Indices of the flight's samples: in flight, less the trailing idle/landing run."""
    airborne = np.flatnonzero(series.airborne)
    return airborne[: flight_length([series.states[i] for i in airborne])]


def band(series: ErrorSeries, tol: Tolerances) -> tuple[BoolArray, BoolArray, BoolArray]:
    """Per sample: (in band, in the translation band, in the yaw band); all need active."""
    active = series.active()
    translation = active & (series.distance_m <= tol.position_m)
    yaw = active & (np.abs(series.theta) <= tol.yaw_rad)
    return translation & yaw, translation, yaw


def _runs(ok: BoolArray) -> list[tuple[int, int]]:
    """Maximal runs of True, as (first index, last index)."""
    runs: list[tuple[int, int]] = []
    start: int | None = None
    for i, value in enumerate(ok.tolist()):
        if value and start is None:
            start = i
        elif not value and start is not None:
            runs.append((start, i - 1))
            start = None
    if start is not None:
        runs.append((start, len(ok) - 1))
    return runs


def settling_time(t_s: FloatArray, ok: BoolArray, hold_s: float | None = None) -> float | None:
    """When ``ok`` started to hold for good (``hold_s`` None) or for ``hold_s`` seconds.

    Args:
        t_s: sample times, s.
        ok: per sample, whether the condition holds.
        hold_s: None: ``ok`` must hold from the returned time to the last
            sample. Else: the first run of ``ok`` samples spanning at least
            ``hold_s``.

    Returns:
        The time of the run's first sample, s, or None.
    """
    if hold_s is not None and not (math.isfinite(hold_s) and hold_s >= 0):
        raise ValueError(f"hold_s must be a non-negative time, got {hold_s}")
    runs = _runs(ok)
    if not runs:
        return None
    if hold_s is None:
        first, last = runs[-1]
        return float(t_s[first]) if last == len(ok) - 1 else None
    for first, last in runs:
        if float(t_s[last]) - float(t_s[first]) >= hold_s - _TIME_EPS_S:
            return float(t_s[first])
    return None


def translation_overshoot(
    translation: FloatArray, distance_m: FloatArray, position_tolerance_m: float
) -> float | None:
    """Past the goal along the first approach direction, m (samples: active flight only).

    None if there are no samples, ``T_0`` is zero, or |T| never comes within Δ.
    """
    if translation.shape[0] == 0:
        return None
    t0 = translation[0]
    norm = float(np.linalg.norm(t0))
    if norm <= 1e-12:
        return None
    inside = np.flatnonzero(distance_m <= position_tolerance_m)
    if inside.size == 0:
        return None
    approach = t0 / norm
    beyond = -(translation[inside[0] :] @ approach)
    return max(0.0, float(np.max(beyond)))


def yaw_overshoot_deg(theta: FloatArray, yaw_tolerance_rad: float) -> float | None:
    """Past θ = 0 against θ_0's sign, deg (samples: active flight only).

    None if there are no samples, θ_0 is zero, or |θ| never comes within δ.
    """
    if theta.shape[0] == 0 or theta[0] == 0.0:
        return None
    inside = np.flatnonzero(np.abs(theta) <= yaw_tolerance_rad)
    if inside.size == 0:
        return None
    beyond = -math.copysign(1.0, float(theta[0])) * theta[inside[0] :]
    return max(0.0, math.degrees(float(np.max(beyond))))


def state_durations(
    t_s: FloatArray, states: Sequence[str], end_s: float | None = None
) -> dict[str, float]:
    """Seconds per state, each sample's state holding until the next sample.

    The last sample holds until ``end_s`` (default: its own time).
    """
    out: dict[str, float] = {}
    n = len(states)
    for i, state in enumerate(states):
        until = float(t_s[i + 1]) if i + 1 < n else (float(t_s[i]) if end_s is None else end_s)
        out[state] = out.get(state, 0.0) + max(0.0, until - float(t_s[i]))
    return out


def compute_metrics(
    series: ErrorSeries,
    tol: Tolerances,
    *,
    hold_s: float | None = None,
    steady_window_s: float = DEFAULT_STEADY_WINDOW_S,
    end_s: float | None = None,
) -> Metrics:
    """Every number of one slave's episode (definitions in the module docstring).

    Args:
        series: the episode, times in s since its start.
        tol: Δ and δ.
        hold_s: the hold window of the time to converge, s; None: to the end.
        steady_window_s: W, s.
        end_s: until when the last sample's state holds, s (for time in failsafe).
    """
    if not (math.isfinite(steady_window_s) and steady_window_s > 0):
        raise ValueError(f"steady_window_s must be positive, got {steady_window_s}")
    flight = flight_samples(series)
    n_flight = int(flight.size)
    t = series.t_s[flight]
    in_band, in_translation, in_yaw = (b[flight] for b in band(series, tol))
    active = series.active()[flight]
    idx = np.flatnonzero(active)
    distance = series.distance_m[flight][idx]
    theta = series.theta[flight][idx]
    translation = series.translation[flight][idx]

    steady_mean = steady_rms = steady_yaw = None
    if idx.size:
        window = t[idx] >= float(t[-1]) - steady_window_s - _TIME_EPS_S
        if np.any(window):
            d_w = distance[window]
            steady_mean = float(np.mean(d_w))
            steady_rms = float(np.sqrt(np.mean(d_w**2)))
            steady_yaw = math.degrees(float(np.mean(np.abs(theta[window]))))

    durations = state_durations(series.t_s, series.states, end_s)
    failsafe = np.array([s in FAILSAFE_STATES for s in series.states], dtype=bool)
    converge = settling_time(t, in_band, hold_s)

    def first(values: FloatArray) -> float | None:
        return float(values[0]) if values.size else None

    def last(values: FloatArray) -> float | None:
        return float(values[-1]) if values.size else None

    def deg(value: float | None) -> float | None:
        return None if value is None else math.degrees(value)

    return Metrics(
        samples=len(series),
        flight_samples=n_flight,
        flight_duration_s=float(t[-1] - t[0]) if n_flight else 0.0,
        flight_end_s=float(t[-1]) if n_flight else None,
        initial_distance_m=first(distance),
        initial_theta_deg=deg(first(theta)),
        final_distance_m=last(distance),
        final_theta_deg=deg(last(theta)),
        converged=converge is not None,
        time_to_converge_s=converge,
        translation_converge_s=settling_time(t, in_translation, hold_s),
        yaw_converge_s=settling_time(t, in_yaw, hold_s),
        hold_s=hold_s,
        overshoot_m=translation_overshoot(translation, distance, tol.position_m),
        yaw_overshoot_deg=yaw_overshoot_deg(theta, tol.yaw_rad),
        steady_window_s=steady_window_s,
        steady_error_mean_m=steady_mean,
        steady_error_rms_m=steady_rms,
        steady_yaw_error_deg=steady_yaw,
        failsafe_s=sum(durations.get(s, 0.0) for s in FAILSAFE_STATES),
        failsafe_hover_s=durations.get("failsafe_hover", 0.0),
        landing_s=durations.get("landing", 0.0),
        failsafe_episodes=len(_runs(failsafe)),
    )
