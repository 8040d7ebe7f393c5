"""The link's clock: every wait of the link and of the mission protocol reads the time from
one `Clock`, so that a test (or a SITL run in lockstep) can advance time itself.

A deadline is a time in that clock (`clock.now() + seconds`). The real clock is monotonic
time; `SimulatedClock` stands still until it is advanced, as ArduPilot's autotest steps
its simulator, so a 30 s timeout is tested in milliseconds of wall time.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """Seconds since an arbitrary start, and a way to let them pass."""

    def now(self) -> float:
        """The current time, in seconds; only differences mean anything."""
        ...

    def sleep(self, seconds: float) -> None:
        """Let `seconds` pass (a real clock waits; a simulated one is advanced)."""
        ...


class MonotonicClock:
    """The real clock: `time.monotonic()`, immune to the wall clock being set."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        time.sleep(max(seconds, 0.0))


MONOTONIC = MonotonicClock()


class SimulatedClock:
    """A clock that moves only when told to: `advance` (or `sleep`, or `advance_to`)."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = start

    def now(self) -> float:
        return self._now

    def sleep(self, seconds: float) -> None:
        self.advance(seconds)

    def advance(self, seconds: float) -> None:
        if seconds > 0:
            self._now += seconds

    def advance_to(self, when: float) -> None:
        """Move on to `when` (never back)."""
        self._now = max(self._now, when)
