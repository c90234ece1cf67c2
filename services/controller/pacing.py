"""At most N commands a second, on average, computed on frames as they arrive."""

from __future__ import annotations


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
