"""At most N commands a second, on average, computed on frames as they arrive."""

from __future__ import annotations

from collections import deque


class Pacer:
    """Decides which frames get a command so that the mean rate is at most ``rate_hz``.

    Deadlines advance by exactly one period, so frames at 100 Hz paced to
    30 Hz give 30 commands a second (intervals of 30 and 40 ms), not 25; after
    a pause the schedule restarts from the next frame instead of bursting.
    Pure: the caller passes the time.
    """

    def __init__(self, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate must be positive, got {rate_hz!r}")
        self.period_ns = round(1e9 / rate_hz)
        self._due_ns: int | None = None

    def due(self, now_ns: int) -> bool:
        """Whether :meth:`ready` would say yes at ``now_ns``; the slot is not taken."""
        return self._due_ns is None or now_ns >= self._due_ns

    def ready(self, now_ns: int) -> bool:
        """Whether a command may go out at ``now_ns``; if so, the slot is taken."""
        if self._due_ns is not None and now_ns < self._due_ns:
            return False
        if self._due_ns is None or now_ns - self._due_ns >= self.period_ns:
            self._due_ns = now_ns + self.period_ns
        else:
            self._due_ns += self.period_ns
        return True

    def reset(self) -> None:
        """The next frame may go at once."""
        self._due_ns = None


class CommandRate:
    """Commands a second over the last ``window_ns``, to tell a controller that falls
    behind its control rate. Pure: the caller passes the time.

    Args:
        rate_hz: the control rate the commands should keep.
        window_ns: how far back to count.
        tolerance: lagging is a rate more than this fraction below ``rate_hz``, until it
            is back within half of it (a rate at the threshold would flap: a 2 s window
            counts in steps of 0.5 Hz, and 28.0 and 28.5 commands/s straddle 30 Hz's
            5 %, which logged a warning and a recovery ten times a second).
    """

    def __init__(
        self, rate_hz: float, window_ns: int = 2_000_000_000, tolerance: float = 0.05
    ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate must be positive, got {rate_hz!r}")
        self.rate_hz = rate_hz
        self.window_ns = window_ns
        self.tolerance = tolerance
        self._stamps: deque[int] = deque()
        self._since_ns: int | None = None
        self._lagging = False

    def note(self, now_ns: int) -> None:
        """One command went out at ``now_ns``."""
        if self._since_ns is None:
            self._since_ns = now_ns
        self._stamps.append(now_ns)
        self._trim(now_ns)

    def reset(self) -> None:
        """Commanding stopped: the next window starts with the next command."""
        self._stamps.clear()
        self._since_ns = None
        self._lagging = False

    def rate(self, now_ns: int) -> float | None:
        """Commands a second over the window ending at ``now_ns``; None until commands
        have gone out for one whole window."""
        if self._since_ns is None or now_ns - self._since_ns < self.window_ns:
            return None
        self._trim(now_ns)
        return len(self._stamps) * 1e9 / self.window_ns

    def lagging(self, now_ns: int) -> bool:
        """Whether the rate is more than ``tolerance`` below ``rate_hz`` (or, once it
        was, still more than half of ``tolerance`` below)."""
        rate = self.rate(now_ns)
        allowed = self.tolerance / 2 if self._lagging else self.tolerance
        self._lagging = rate is not None and rate < (1.0 - allowed) * self.rate_hz
        return self._lagging

    def _trim(self, now_ns: int) -> None:
        stamps, start = self._stamps, now_ns - self.window_ns
        while stamps and stamps[0] <= start:
            stamps.popleft()
