"""Our ground station and our SITL vehicle's mission protocol in one process, on one
simulated clock, stepped in lockstep as ArduPilot's autotest steps its simulator.

`LockstepLink` is the ground station's `Link`: what it sends reaches the vehicle's
`VehicleMissions` (flightsim/sitl/missions.py) after `latency_s` of simulated time, and
the vehicle's answers come back the same way. When the ground station waits, the clock
jumps to the next event, whichever comes first: a message arriving at either end, the
vehicle's own deadline (a re-request, a cancel), or the ground station's deadline. So a
30 s timeout passes in microseconds of wall time, and a test asserts on simulated time,
which no load on the machine can move. `drop_up` / `drop_down` lose chosen messages.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from flightsim.sitl.missions import Sender, VehicleMissions
from mission_planner.link.clock import SimulatedClock
from mission_planner.link.mavlink import GCS_SYSTEM_ID, MissionMessage

GCS: Sender = (GCS_SYSTEM_ID, 190)  # our ground station, as the vehicle sees it
Drop = Callable[[MissionMessage], bool]  # whether to lose this message


def never(_message: MissionMessage) -> bool:
    return False


@dataclass(frozen=True)
class Sent:
    """One message on the wire: when it was sent (simulated seconds), which way, what."""

    at: float
    up: bool  # ground station to vehicle
    message: MissionMessage
    lost: bool = False


@dataclass(kw_only=True)
class LockstepLink:
    """The ground station's end of a simulated link to `vehicle` (see the module's doc)."""

    vehicle: VehicleMissions
    clock: SimulatedClock = field(default_factory=SimulatedClock)
    latency_s: float = 0.005
    drop_up: Drop = never
    drop_down: Drop = never
    sender: Sender = GCS
    wire: list[Sent] = field(default_factory=list)  # every message, in the order sent
    _up: list[tuple[float, int, MissionMessage]] = field(default_factory=list)
    _down: list[tuple[float, int, MissionMessage]] = field(default_factory=list)
    _order: itertools.count[int] = field(default_factory=itertools.count)

    def send(self, message: MissionMessage) -> None:
        self._put(self._up, message, up=True, lost=self.drop_up(message))

    def _put(
        self, queue: list[tuple[float, int, MissionMessage]], message: MissionMessage, *,
        up: bool, lost: bool,
    ) -> None:  # fmt: skip
        now = self.clock.now()
        self.wire.append(Sent(now, up, message, lost))
        if not lost:
            heapq.heappush(queue, (now + self.latency_s, next(self._order), message))

    def receive(self, deadline: float) -> MissionMessage | None:
        """The vehicle's next message, the clock stepped to each event on the way; None
        once the clock reaches `deadline`."""
        while True:
            now = self.clock.now()
            self._step_vehicle(now)
            if self._down and self._down[0][0] <= now:
                return heapq.heappop(self._down)[2]
            if now >= deadline:
                return None
            self.clock.advance_to(min(deadline, self._next_event()))

    def _step_vehicle(self, now: float) -> None:
        """Deliver what reached the vehicle by `now`, then let it act on its deadline."""
        while self._up and self._up[0][0] <= now:
            message = heapq.heappop(self._up)[2]
            self._answer(self.vehicle.handle(message, self.sender, now))
        self._answer(self.vehicle.poll(now))

    def _answer(self, replies: list[tuple[object, Sender]]) -> None:
        for reply, to in replies:
            # Only the mission messages addressed to us (or broadcast) reach a Link:
            # STATUSTEXT and another station's answers do not.
            if isinstance(reply, MissionMessage) and to in (self.sender, (0, 0)):
                self._put(self._down, reply, up=False, lost=self.drop_down(reply))

    def _next_event(self) -> float:
        arrivals = [queue[0][0] for queue in (self._up, self._down) if queue]
        return min([*arrivals, self.vehicle.next_poll, math.inf])

    def sent(self, kind: type, *, up: bool = True) -> list[Sent]:
        """The messages of `kind` sent one way, lost ones included."""
        return [s for s in self.wire if s.up == up and isinstance(s.message, kind)]
