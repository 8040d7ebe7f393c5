"""The link's clock: every wait of the link and of the mission protocol reads the time from
one `Clock`, so that a test (or a SITL run in lockstep) can advance time itself.

A deadline is a time in that clock (`clock.now() + seconds`). The real clock is monotonic
time; `SimulatedClock` stands still until it is advanced, as ArduPilot's autotest steps
its simulator, so a 30 s timeout is tested in milliseconds of wall time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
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


# -- the protocol's timing: what each wait of a transfer may last, in the clock's seconds --


@dataclass(frozen=True, kw_only=True)
class Timing:
    """Timeouts and retry budgets. `timeout_s`: waiting for the vehicle (its next request,
    count or ack); `item_timeout_s`: waiting for an item we requested; `retries`: resends
    (or silent periods) per step before the step fails; `attempts`: restarts of a whole
    transfer after a timeout or a verify mismatch; `ready_wait_s`: how long a vehicle that is
    there (its heartbeat came) but starting up (BOOT, CALIBRATING) is waited for, refusals
    while it starts included."""

    timeout_s: float = 1.5
    item_timeout_s: float = 0.25
    retries: int = 5
    attempts: int = 3
    ready_wait_s: float = 30.0  # for a vehicle whose heartbeat says it is starting up

    @classmethod
    def from_timeout(
        cls, timeout_s: float, *, retries: int = 5, attempts: int = 3, ready_wait_s: float = 30.0
    ) -> Timing:
        """QGC's 1500/250 ms ratio kept when the user scales the timeout."""
        return cls(
            timeout_s=timeout_s,
            item_timeout_s=timeout_s / 6,
            retries=retries,
            attempts=attempts,
            ready_wait_s=ready_wait_s,
        )

    @property
    def step_budget_s(self) -> float:
        """Longest silence one step tolerates before it fails: (retries + 1) * timeout."""
        return (self.retries + 1) * self.timeout_s

    @property
    def heartbeat_wait_s(self) -> float:
        """How long to wait for the vehicle's heartbeat: the step budget, but at least 3 s,
        since vehicles beat at 1 Hz whatever our timeout."""
        return max(self.step_budget_s, 3.0)

    @property
    def worst_case_s(self) -> float:
        """Upper bound on the silence one list's transfer waits through before it fails."""
        return self.attempts * self.step_budget_s

    def list_budget_s(self, count: int) -> float:
        """The total deadline of one list's transfer (upload, read-back and their restarts)
        on a link that answers but loses messages: the dead-link bound plus
        `ITEM_BUDGET_TIMEOUTS` timeouts per item, so a longer list gets a longer budget."""
        return self.worst_case_s + ITEM_BUDGET_TIMEOUTS * max(count, 1) * self.timeout_s


# Per item of a list, how many `timeout_s` its transfer may take in all on a lossy link
# before the transfer gives up: at 35 % loss each way a peer that abandons a transfer
# after five silent re-requests (MAVSDK) completes one attempt in three or four.
ITEM_BUDGET_TIMEOUTS = 10
