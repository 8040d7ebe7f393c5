"""The mission protocol, ground-station side, as event-driven state machines: one transfer
base (`Transfer`) for the mission, geofence and rally lists alike, and one loop (`run`)
that is the only place that receives.

A machine holds no clock and never waits: it is told each message (`on_message`) and
each deadline that passed in silence (`on_tick`), with the time, and answers with a
`Step`: what to send, and until when to wait for the next message. It raises the link's
errors (`link.errors`) when the transfer fails, and is `done` once it succeeded. So a
test drives it message by message in simulated time, and `run` drives it over a real
link in the link's own clock. The timeouts and retries are QGroundControl's
(`transfer.Timing`); the vehicle side is `flightsim/sitl/missions.py`.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Generic, TypeVar

from mission_planner.link.errors import (
    ProtocolViolation,
    TransferCancelled,
    TransferTimeout,
    UploadUnconfirmed,
    ack_failure,
    list_name,
)
from mission_planner.link.mavlink import (
    Link,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionItemMessage,
    MissionMessage,
    MissionRequest,
    MissionRequestList,
    MissionResult,
)
from mission_planner.mission.model import MissionItem

if TYPE_CHECKING:
    from mission_planner.link.clock import Timing

log = logging.getLogger(__name__)

Progress = Callable[[int, int], None]  # (items done, items in total)
T = TypeVar("T")


@dataclass(frozen=True)
class Step:
    """A machine's answer: the messages to send now, then how long to wait for the next
    message: until `until` (a time in the clock the machine is driven by)."""

    send: tuple[MissionMessage, ...]
    until: float


class Transfer(ABC, Generic[T]):
    """One transfer of one list (`mission_type`): the state, and the events that move it.

    `start` sends the opening message; `on_message` takes what the vehicle sent,
    `on_tick` the silence until the last step's deadline. A message for another list, or
    one the state does not expect, leaves the state and the deadline as they were. Once
    the transfer succeeded, `done` is set and `value` is its outcome."""

    def __init__(self, mission_type: int, timing: Timing) -> None:
        self.mission_type = mission_type
        self.timing = timing
        self.what = list_name(mission_type)
        self.deadline = 0.0
        self.done = False
        self.value: T | None = None

    @abstractmethod
    def start(self, now: float) -> Step: ...

    @abstractmethod
    def on_message(self, message: MissionMessage, now: float) -> Step: ...

    @abstractmethod
    def on_tick(self, now: float) -> Step: ...

    def wait(self, *send: MissionMessage, until: float | None = None) -> Step:
        """Send `send`, then wait until `until` (the deadline so far when None)."""
        if until is not None:
            self.deadline = until
        return Step(send, self.deadline)

    def finish(self, value: T, *send: MissionMessage) -> Step:
        """The transfer succeeded with `value`, once `send` is sent."""
        self.done, self.value = True, value
        return Step(send, self.deadline)

    def ours(self, message: MissionMessage) -> bool:
        """Whether `message` belongs to this transfer's list."""
        return getattr(message, "mission_type", None) == self.mission_type


def run(link: Link, machine: Transfer[T]) -> T:
    """Drive `machine` over `link` until it is done (its value) or fails (its error): the
    one loop of the mission protocol that receives. Deadlines are in `link.clock`."""
    clock = link.clock
    step = machine.start(clock.now())
    while True:
        for message in step.send:
            link.send(message)
        if machine.done:
            return machine.value  # type: ignore[return-value]
        received = link.receive(step.until)
        now = clock.now()
        step = machine.on_tick(now) if received is None else machine.on_message(received, now)


# ---------------------------------------------------------------------------------------
# Upload: MISSION_COUNT, an item for each request, then the vehicle's MISSION_ACK.


class Upload(Transfer[None]):
    """Upload `items` once. Done only when the vehicle acknowledged with ACCEPTED after
    asking for every item. With `read_back` (a read-back will follow), an ACK lost after
    the last item, or an ACCEPTED that came before every item was requested, raises
    `UploadUnconfirmed`: the read-back, not a new upload, tells whether the vehicle has
    it."""

    def __init__(
        self,
        items: Sequence[MissionItem],
        *,
        mission_type: int,
        timing: Timing,
        progress: Progress | None = None,
        read_back: bool = False,
    ) -> None:
        super().__init__(mission_type, timing)
        self.items = tuple(items)
        self.progress = progress
        self.read_back = read_back
        self.requested: set[int] = set()
        self.last_sent: MissionItem | None = None  # what a refusal answers
        # An ACCEPTED ack before every item was requested: a partial mission, or, on a
        # link that reorders or duplicates, the late ack of an earlier attempt. Which one
        # shows if the vehicle goes on requesting items; if it falls silent, the former.
        self.early_ack: int | None = None
        self.silent_periods = 0

    @property
    def count(self) -> int:
        return len(self.items)

    def start(self, now: float) -> Step:
        log.info("uploading %d %s items", self.count, self.what)
        return self.wait(self._count(), until=now + self.timing.timeout_s)

    def _count(self) -> MissionCount:
        return MissionCount(count=self.count, mission_type=self.mission_type)

    def on_message(self, message: MissionMessage, now: float) -> Step:
        if not self.ours(message):
            return self.wait()
        match message:
            case MissionRequest(seq=seq):
                return self._requested(seq, now)
            case MissionAck(result=result):
                return self._acknowledged(result)
        return self.wait()

    def _requested(self, seq: int, now: float) -> Step:
        if seq >= self.count:
            raise ProtocolViolation(
                f"the vehicle requested {self.what} item {seq} of a {self.count}-item upload"
            )
        if seq in self.requested:
            log.debug("the vehicle asked for %s item %d again", self.what, seq)
        self.last_sent = self.items[seq]
        item = MissionItemMessage(item=self.last_sent, mission_type=self.mission_type)
        if seq not in self.requested:
            self.requested.add(seq)
            if self.progress is not None:
                self.progress(len(self.requested), self.count)
        self.silent_periods = 0
        return self.wait(item, until=now + self.timing.timeout_s)

    def _acknowledged(self, result: int) -> Step:
        if result == MissionResult.INVALID_SEQUENCE:
            # ArduPilot's answer to a duplicated item; the upload goes on.
            log.debug("MAV_MISSION_INVALID_SEQUENCE during the %s upload: ignored", self.what)
            return self.wait()
        if result != MissionResult.ACCEPTED:
            raise ack_failure(
                result, self.mission_type, during="upload", count=self.count,
                item=self.last_sent, received=len(self.requested),
            )  # fmt: skip
        if len(self.requested) < self.count:
            log.debug(
                "ACCEPTED after %d of %d %s items: waiting to see whether it is late",
                len(self.requested),
                self.count,
                self.what,
            )
            self.early_ack = len(self.requested)
            return self.wait()
        log.info("the vehicle accepted the %s (%d items)", self.what, self.count)
        return self.finish(None)

    def on_tick(self, now: float) -> Step:
        self.silent_periods += 1
        timing = self.timing
        # As QGC: once every item went out, one silent period means the ACK was lost
        # (vehicles do not resend it); before that the vehicle may still re-request.
        all_sent = self.count > 0 and len(self.requested) == self.count
        if self.early_ack is not None and (self.silent_periods > 1 or all_sent):
            raise self._unconfirmed(
                f"the vehicle acknowledged the {self.what} after requesting only "
                f"{self.early_ack} of {self.count} items; it may hold a partial {self.what}",
                ProtocolViolation,
            )
        if self.silent_periods > timing.retries or all_sent:
            raise self._silence()
        until = now + timing.timeout_s
        if not self.requested:
            # The count or the first request was lost; the vehicle drives the rest.
            log.debug(
                "no request for %s items after %g s: MISSION_COUNT again (retry %d of %d)",
                self.what,
                timing.timeout_s,
                self.silent_periods,
                timing.retries,
            )
            return self.wait(self._count(), until=until)
        log.debug(
            "the vehicle is silent after %d of %d %s items (period %d of %d)",
            len(self.requested),
            self.count,
            self.what,
            self.silent_periods,
            timing.retries,
        )
        return self.wait(until=until)

    def _silence(self) -> TransferTimeout | ProtocolViolation:
        """The error once the vehicle fell silent for good, by how far the upload got."""
        timing, what = self.timing, self.what
        if not self.requested:
            return TransferTimeout(
                f"the vehicle did not answer MISSION_COUNT for the {what} "
                f"({timing.retries} retries, {timing.timeout_s:g} s apart)"
            )
        if len(self.requested) < self.count:
            return TransferTimeout(
                f"the vehicle stopped requesting {what} items after {len(self.requested)} "
                f"of {self.count} (silent for {timing.step_budget_s:g} s)"
            )
        return self._unconfirmed(
            f"no MISSION_ACK from the vehicle after the last {what} item "
            f"(silent for {timing.timeout_s:g} s)",
            TransferTimeout,
        )

    def _unconfirmed(
        self, text: str, otherwise: type[TransferTimeout | ProtocolViolation]
    ) -> TransferTimeout | ProtocolViolation:
        """`UploadUnconfirmed` when a read-back will settle it, else `otherwise`."""
        return UploadUnconfirmed(text) if self.read_back else otherwise(text)


# ---------------------------------------------------------------------------------------
# Download: MISSION_REQUEST_LIST, the vehicle's MISSION_COUNT, a request per item, our ACK.


@dataclass(kw_only=True)
class Partial:
    """What a download attempt got: the count the vehicle gave and the items received
    (kept for a caller to inspect after a timeout)."""

    count: int | None = None
    items: dict[int, MissionItem] = field(default_factory=dict)


class Download(Transfer[tuple[MissionItem, ...]]):
    """Download the vehicle's list once. The count is asked for `retries` more times,
    `timeout_s` apart; then each missing item is requested (any order of arrival
    accepted), again every `item_timeout_s`, `retries` times; the attempt fails then,
    after `step_budget_s` of silence, or at `until`, and the caller starts a new one.

    Each MISSION_REQUEST_LIST starts a new download: MAVSDK's server then answers only
    requests in order from seq 0 ("sequence incorrect" otherwise), so what an earlier
    attempt got cannot be resumed from; within an attempt, every item received is kept
    (`partial`) and only the missing ones are asked for again."""

    def __init__(
        self,
        *,
        mission_type: int,
        timing: Timing,
        progress: Progress | None = None,
        partial: Partial | None = None,
        until: float | None = None,
    ) -> None:
        super().__init__(mission_type, timing)
        self.progress = progress
        self.partial = partial if partial is not None else Partial()
        self.until = until
        self.count: int | None = None  # None while the count is asked for
        self.count_requests = 0
        self.missing = 0  # lowest seq not yet received
        self.requests = self.tries = 0  # item requests in all, and for the item awaited
        self.heard = 0.0  # when the vehicle last sent us anything

    @property
    def received(self) -> dict[int, MissionItem]:
        return self.partial.items

    def start(self, now: float) -> Step:
        log.info("downloading the %s", self.what)
        return self._request_list(now)

    def _request_list(self, now: float) -> Step:
        if self.count_requests:
            log.debug(
                "no MISSION_COUNT: MISSION_REQUEST_LIST again (retry %d)", self.count_requests
            )
        self.count_requests += 1
        request = MissionRequestList(mission_type=self.mission_type)
        return self.wait(request, until=now + self.timing.timeout_s)

    def on_message(self, message: MissionMessage, now: float) -> Step:
        if self.count is None:
            return self._counting(message, now)
        self.heard = now
        if not self.ours(message):
            return self.wait()
        match message:
            case MissionItemMessage(item=item):
                return self._item(item, now)
            case MissionAck(result=result) if result not in (
                MissionResult.ACCEPTED,
                MissionResult.INVALID_SEQUENCE,
            ):
                raise ack_failure(result, self.mission_type, during="download")
        return self.wait()

    def _counting(self, message: MissionMessage, now: float) -> Step:
        if not self.ours(message):
            return self.wait()
        match message:
            case MissionCount(count=count):
                return self._counted(count, now)
            case MissionAck(result=result) if result != MissionResult.ACCEPTED:
                raise ack_failure(result, self.mission_type, during="download")
        return self.wait()

    def _counted(self, count: int, now: float) -> Step:
        log.info("the vehicle holds %d %s items", count, self.what)
        self.count = count
        self.partial.count, self.partial.items = count, {}
        if count == 0:
            return self._complete()
        self.requests = self.tries = 1
        self.heard = now
        return self.wait(self._request_item(), until=now + self.timing.item_timeout_s)

    def _request_item(self) -> MissionRequest:
        return MissionRequest(seq=self.missing, mission_type=self.mission_type)

    def _item(self, item: MissionItem, now: float) -> Step:
        count = self.count
        assert count is not None
        if not 0 <= item.seq < count or item.seq in self.received:
            return self.wait()
        self.received[item.seq] = item
        if self.progress is not None:
            self.progress(len(self.received), count)
        if item.seq != self.missing:
            return self.wait()
        while self.missing in self.received:
            self.missing += 1
        self.tries = 1
        if self.missing >= count:
            return self._complete()
        self.requests += 1
        return self.wait(self._request_item(), until=now + self.timing.item_timeout_s)

    def _complete(self) -> Step:
        count = self.count or 0
        items = tuple(self.received[seq] for seq in range(count))
        ack = MissionAck(result=MissionResult.ACCEPTED, mission_type=self.mission_type)
        return self.finish(items, ack)

    def on_tick(self, now: float) -> Step:
        timing = self.timing
        if self.count is None:
            if self.count_requests > timing.retries:
                raise TransferTimeout(
                    f"the vehicle did not answer MISSION_REQUEST_LIST for the {self.what} "
                    f"({timing.retries} retries, {timing.timeout_s:g} s apart)"
                )
            return self._request_list(now)
        lost = f"{self.what} item {self.missing} of {self.count} did not arrive"
        got = f"{len(self.received)} items in"
        if self.tries > timing.retries:
            # A peer that drops a download after a few unanswered requests (MAVSDK)
            # answers no more requests until a new MISSION_REQUEST_LIST: start over.
            raise TransferTimeout(
                f"{lost} ({self.tries} requests, {timing.item_timeout_s:g} s apart; {got})"
            )
        if now - self.heard >= timing.step_budget_s:
            raise TransferTimeout(
                f"{lost}: the vehicle was silent for {timing.step_budget_s:g} s ({got})"
            )
        if self.until is not None and now >= self.until:
            raise TransferTimeout(
                f"{lost} within the transfer's deadline ({self.requests} requests, {got})"
            )
        log.debug("%s item %d did not arrive: requesting it again", self.what, self.missing)
        self.requests += 1
        self.tries += 1
        return self.wait(self._request_item(), until=now + timing.item_timeout_s)


# ---------------------------------------------------------------------------------------
# Clear: MISSION_CLEAR_ALL, resent until the vehicle acknowledges it.


class Clear(Transfer[None]):
    """Clear one list (or MAV_MISSION_TYPE_ALL): MISSION_CLEAR_ALL, sent again `retries`
    times `timeout_s` apart while no MISSION_ACK comes."""

    def __init__(self, *, mission_type: int, timing: Timing) -> None:
        super().__init__(mission_type, timing)
        self.sent = 0

    def start(self, now: float) -> Step:
        log.info("clearing the %s", self.what)
        return self._clear_all(now)

    def _clear_all(self, now: float) -> Step:
        if self.sent:
            log.debug("no MISSION_ACK: MISSION_CLEAR_ALL again (retry %d)", self.sent)
        self.sent += 1
        message = MissionClearAll(mission_type=self.mission_type)
        return self.wait(message, until=now + self.timing.timeout_s)

    def on_message(self, message: MissionMessage, now: float) -> Step:
        if not (self.ours(message) and isinstance(message, MissionAck)):
            return self.wait()
        if message.result == MissionResult.ACCEPTED:
            return self.finish(None)
        failure = ack_failure(message.result, self.mission_type, during="clear")
        if isinstance(failure, TransferCancelled):
            # Not an answer to CLEAR_ALL (ArduPilot answers it ACCEPTED or ERROR) but the
            # late end of an upload: ours is still coming.
            log.debug("%s: ignored while clearing", failure)
            return self.wait()
        raise failure

    def on_tick(self, now: float) -> Step:
        if self.sent > self.timing.retries:
            raise TransferTimeout(
                f"the vehicle did not acknowledge MISSION_CLEAR_ALL ({self.timing.retries} "
                f"retries, {self.timing.timeout_s:g} s apart)"
            )
        return self._clear_all(now)
