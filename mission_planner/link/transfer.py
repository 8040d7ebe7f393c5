"""The MAVLink mission protocol over a `Link`, ground-station side: upload, download, clear
and verify. (The vehicle side is the SITL vehicle's: flightsim/sitl/missions.py.)

Timing follows QGroundControl's PlanManager: 1500 ms while waiting for the vehicle,
250 ms while we request an item, 5 retries; on top of that a whole transfer is restarted
(`attempts`) when the vehicle falls silent or the read-back does not match.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from mission_planner.errors import UserError
from mission_planner.link.mavlink import (
    Link,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionItemMessage,
    MissionRequest,
    MissionRequestList,
    MissionResult,
    MissionType,
    item_fields,
    mission_result_description,
    mission_result_name,
    over_the_wire,
)
from mission_planner.mission.model import (
    FenceCircle,
    Firmware,
    HomePosition,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
)

log = logging.getLogger(__name__)
FENCE_CIRCLES = (MavCmd.NAV_FENCE_CIRCLE_INCLUSION, MavCmd.NAV_FENCE_CIRCLE_EXCLUSION)

Progress = Callable[[int, int], None]  # (items done, items in total)


class TransferError(UserError):
    """An upload, download or clear that the vehicle refused or that did not complete."""

    exit_code = 1


class TransferTimeout(TransferError):
    """The vehicle stopped answering within the retry budget."""


class MissionRefused(TransferError):
    """The vehicle answered with an error MISSION_ACK; `result` is its MAV_MISSION_RESULT."""

    def __init__(self, result: int, mission_type: int, *, during: str) -> None:
        self.result = result
        self.result_name = mission_result_name(result)
        self.mission_type = mission_type
        description = mission_result_description(result)
        detail = f" ({description})" if description else ""
        super().__init__(
            f"vehicle refused the {_list_name(mission_type)} {during}: {self.result_name}{detail}"
        )


class ProtocolViolation(TransferError):
    """The vehicle broke the protocol (asked for an item that does not exist, acknowledged
    a mission it had not fully received)."""


class VerifyMismatch(TransferError):
    """The read-back differs from what was uploaded; `differences` lists how."""

    def __init__(self, differences: Sequence[str], mission_type: int) -> None:
        self.differences = tuple(differences)
        shown = "; ".join(self.differences[:3])
        more = f" (and {len(self.differences) - 3} more)" if len(self.differences) > 3 else ""
        super().__init__(
            f"verify failed: the {_list_name(mission_type)} read back from the vehicle "
            f"differs from the one uploaded: {shown}{more}"
        )


def _list_name(mission_type: int) -> str:
    names: dict[int, str] = {
        MissionType.FENCE: "geofence",
        MissionType.RALLY: "rally points",
        MissionType.ALL: "mission lists",
    }
    return names.get(mission_type, "mission")


@dataclass(frozen=True, kw_only=True)
class Timing:
    """Timeouts and retry budgets. `timeout_s`: waiting for the vehicle (its next request,
    count or ack); `item_timeout_s`: waiting for an item we requested; `retries`: resends
    (or silent periods) per step before the step fails; `attempts`: restarts of a whole
    transfer after a timeout or a verify mismatch."""

    timeout_s: float = 1.5
    item_timeout_s: float = 0.25
    retries: int = 5
    attempts: int = 3

    @classmethod
    def from_timeout(cls, timeout_s: float, *, retries: int = 5, attempts: int = 3) -> Timing:
        """QGC's 1500/250 ms ratio kept when the user scales the timeout."""
        return cls(
            timeout_s=timeout_s, item_timeout_s=timeout_s / 6, retries=retries, attempts=attempts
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


# ---------------------------------------------------------------------------------------
# One transfer, GCS side.


def upload_items(
    link: Link,
    items: Sequence[MissionItem],
    *,
    mission_type: int = MissionType.MISSION,
    timing: Timing = Timing(),
    progress: Progress | None = None,
) -> None:
    """Upload `items` once: MISSION_COUNT, answer each request, end on MISSION_ACK.

    Returns only when the vehicle acknowledged with MAV_MISSION_ACCEPTED after asking for
    every item.
    """
    count = len(items)
    what = _list_name(mission_type)
    log.info("uploading %d %s items", count, what)
    link.send(MissionCount(count=count, mission_type=mission_type))
    requested: set[int] = set()
    # An ACCEPTED ack before every item was requested: a partial mission, or, on a link that
    # reorders or duplicates, the late ack of an earlier attempt. Which one shows if the
    # vehicle goes on requesting items; if it falls silent instead, it is the former.
    early_ack: int | None = None
    silent_periods = 0
    deadline = time.monotonic() + timing.timeout_s
    while True:
        message = link.receive(deadline)
        if message is None:
            silent_periods += 1
            # As QGC: once every item went out, one silent period means the ACK was lost
            # (vehicles do not resend it); before that the vehicle may still re-request.
            all_sent = count > 0 and len(requested) == count
            if early_ack is not None and (silent_periods > 1 or all_sent):
                raise ProtocolViolation(
                    f"the vehicle acknowledged the {what} after requesting only "
                    f"{early_ack} of {count} items; it may hold a partial {what}"
                )
            if silent_periods > timing.retries or all_sent:
                if not requested:
                    raise TransferTimeout(
                        f"the vehicle did not answer MISSION_COUNT for the {what} "
                        f"({timing.retries} retries, {timing.timeout_s:g} s apart)"
                    )
                if len(requested) < count:
                    raise TransferTimeout(
                        f"the vehicle stopped requesting {what} items after {len(requested)} "
                        f"of {count} (silent for {timing.step_budget_s:g} s)"
                    )
                raise TransferTimeout(
                    f"no MISSION_ACK from the vehicle after the last {what} item "
                    f"(silent for {timing.timeout_s:g} s)"
                )
            if not requested:
                # The count or the first request was lost; the vehicle drives the rest.
                log.debug(
                    "no request for %s items after %g s: MISSION_COUNT again (retry %d of %d)",
                    what,
                    timing.timeout_s,
                    silent_periods,
                    timing.retries,
                )
                link.send(MissionCount(count=count, mission_type=mission_type))
            else:
                log.debug(
                    "the vehicle is silent after %d of %d %s items (period %d of %d)",
                    len(requested),
                    count,
                    what,
                    silent_periods,
                    timing.retries,
                )
            deadline = time.monotonic() + timing.timeout_s
            continue
        match message:
            case MissionRequest(seq=seq, mission_type=mt) if mt == mission_type:
                if seq >= count:
                    raise ProtocolViolation(
                        f"the vehicle requested {what} item {seq} of a {count}-item upload"
                    )
                if seq in requested:
                    log.debug("the vehicle asked for %s item %d again", what, seq)
                link.send(MissionItemMessage(item=items[seq], mission_type=mission_type))
                if seq not in requested:
                    requested.add(seq)
                    if progress is not None:
                        progress(len(requested), count)
                silent_periods = 0
                deadline = time.monotonic() + timing.timeout_s
            case MissionAck(result=result, mission_type=mt) if mt == mission_type:
                if result == MissionResult.INVALID_SEQUENCE:
                    # ArduPilot's answer to a duplicated item; the upload goes on.
                    log.debug("MAV_MISSION_INVALID_SEQUENCE during the %s upload: ignored", what)
                    continue
                if result != MissionResult.ACCEPTED:
                    raise MissionRefused(result, mission_type, during="upload")
                if len(requested) < count:
                    log.debug(
                        "ACCEPTED after %d of %d %s items: waiting to see whether it is late",
                        len(requested),
                        count,
                        what,
                    )
                    early_ack = len(requested)
                    continue
                log.info("the vehicle accepted the %s (%d items)", what, count)
                return
            case _:
                continue


def download_items(
    link: Link,
    *,
    mission_type: int = MissionType.MISSION,
    timing: Timing = Timing(),
    progress: Progress | None = None,
) -> tuple[MissionItem, ...]:
    """Download the vehicle's list once: MISSION_REQUEST_LIST, MISSION_COUNT, a request per
    item (any order of arrival accepted), then our MISSION_ACK."""
    what = _list_name(mission_type)
    log.info("downloading the %s", what)
    count = _request_count(link, mission_type=mission_type, timing=timing)
    log.info("the vehicle holds %d %s items", count, what)
    received: dict[int, MissionItem] = {}
    if count:
        missing = 0  # lowest seq not yet received
        link.send(MissionRequest(seq=missing, mission_type=mission_type))
        resends = 0
        deadline = time.monotonic() + timing.item_timeout_s
        while missing < count:
            message = link.receive(deadline)
            if message is None:
                resends += 1
                if resends > timing.retries:
                    raise TransferTimeout(
                        f"{what} item {missing} of {count} did not arrive "
                        f"({timing.retries + 1} requests, {timing.item_timeout_s:g} s apart)"
                    )
                log.debug(
                    "%s item %d did not arrive: requesting it again (retry %d of %d)",
                    what,
                    missing,
                    resends,
                    timing.retries,
                )
                link.send(MissionRequest(seq=missing, mission_type=mission_type))
                deadline = time.monotonic() + timing.item_timeout_s
                continue
            match message:
                case MissionItemMessage(item=item, mission_type=mt) if mt == mission_type:
                    if not 0 <= item.seq < count or item.seq in received:
                        continue
                    received[item.seq] = item
                    if progress is not None:
                        progress(len(received), count)
                    if item.seq != missing:
                        continue
                    while missing in received:
                        missing += 1
                    resends = 0
                    if missing < count:
                        link.send(MissionRequest(seq=missing, mission_type=mission_type))
                        deadline = time.monotonic() + timing.item_timeout_s
                case MissionAck(result=result, mission_type=mt) if mt == mission_type:
                    if result not in (MissionResult.ACCEPTED, MissionResult.INVALID_SEQUENCE):
                        raise MissionRefused(result, mission_type, during="download")
                case _:
                    continue
    link.send(MissionAck(result=MissionResult.ACCEPTED, mission_type=mission_type))
    return tuple(received[seq] for seq in range(count))


def _request_count(link: Link, *, mission_type: int, timing: Timing) -> int:
    for attempt in range(timing.retries + 1):
        if attempt:
            log.debug("no MISSION_COUNT: MISSION_REQUEST_LIST again (retry %d)", attempt)
        link.send(MissionRequestList(mission_type=mission_type))
        deadline = time.monotonic() + timing.timeout_s
        while (message := link.receive(deadline)) is not None:
            match message:
                case MissionCount(count=count, mission_type=mt) if mt == mission_type:
                    return count
                case MissionAck(result=result, mission_type=mt) if (
                    mt == mission_type and result != MissionResult.ACCEPTED
                ):
                    raise MissionRefused(result, mission_type, during="download")
    raise TransferTimeout(
        f"the vehicle did not answer MISSION_REQUEST_LIST for the {_list_name(mission_type)} "
        f"({timing.retries} retries, {timing.timeout_s:g} s apart)"
    )


def clear(link: Link, *, mission_type: int = MissionType.ALL, timing: Timing = Timing()) -> None:
    """MISSION_CLEAR_ALL, resent until the vehicle acknowledges it."""
    log.info("clearing the %s", _list_name(mission_type))
    for attempt in range(timing.retries + 1):
        if attempt:
            log.debug("no MISSION_ACK: MISSION_CLEAR_ALL again (retry %d)", attempt)
        link.send(MissionClearAll(mission_type=mission_type))
        deadline = time.monotonic() + timing.timeout_s
        while (message := link.receive(deadline)) is not None:
            match message:
                case MissionAck(result=result, mission_type=mt) if mt == mission_type:
                    if result != MissionResult.ACCEPTED:
                        raise MissionRefused(result, mission_type, during="clear")
                    return
    raise TransferTimeout(
        f"the vehicle did not acknowledge MISSION_CLEAR_ALL ({timing.retries} retries, "
        f"{timing.timeout_s:g} s apart)"
    )


def clear_all(link: Link, *, timing: Timing = Timing()) -> tuple[str, ...]:
    """Clear the mission (required), then the geofence and rally lists where the vehicle
    keeps them: one list at a time, since ArduPilot ignores MAV_MISSION_TYPE_ALL.
    Returns the names of the lists the vehicle acknowledged clearing."""
    clear(link, mission_type=MissionType.MISSION, timing=timing)
    cleared = ["mission"]
    optional = replace(timing, retries=min(timing.retries, 1))
    for mission_type in (MissionType.FENCE, MissionType.RALLY):
        try:
            clear(link, mission_type=mission_type, timing=optional)
        except (MissionRefused, TransferTimeout) as exc:
            log.info("the %s was not cleared: %s", _list_name(mission_type), exc)
            continue
        cleared.append(_list_name(mission_type))
    return tuple(cleared)


# ---------------------------------------------------------------------------------------
# Comparing and converting.


def compare_items(
    sent: Sequence[MissionItem], got: Sequence[MissionItem], *, vehicle_home_at_0: bool
) -> list[str]:
    """How `got` (a download) differs from `sent` once both are what MISSION_ITEM_INT can
    carry (1e-7 degrees, 1 cm). With `vehicle_home_at_0` (ArduPilot) seq 0 is the vehicle's
    own home and only has to exist."""
    differences: list[str] = []
    if len(sent) != len(got):
        differences.append(f"the vehicle holds {len(got)} items, {len(sent)} were uploaded")
    for index, (mine, theirs) in enumerate(zip(sent, got, strict=False)):
        if vehicle_home_at_0 and index == 0:
            continue
        expected = over_the_wire(mine)
        if not expected.same_as(theirs):
            shown = ", ".join(_field_differences(expected, theirs)[:2])
            differences.append(f"item {index}: {shown or 'differs'}")
    return differences


_TOLERANCES = (
    ("param1", 1e-4), ("param2", 1e-4), ("param3", 1e-4), ("param4", 1e-4),
    ("latitude_deg", 1e-7), ("longitude_deg", 1e-7), ("altitude_m", 0.01),
)  # fmt: skip


def _field_differences(expected: MissionItem, got: MissionItem) -> list[str]:
    found = [
        f"{name} {getattr(expected, name)!r} != {getattr(got, name)!r}"
        for name in ("seq", "frame", "command", "autocontinue")
        if getattr(expected, name) != getattr(got, name)
    ]
    for name, tolerance in _TOLERANCES:
        a, b = getattr(expected, name), getattr(got, name)
        if (math.isnan(a) != math.isnan(b)) or abs(a - b) > tolerance:
            found.append(f"{name} {a!r} != {b!r}")
    return found


def fence_items(circles: Sequence[FenceCircle]) -> tuple[MissionItem, ...]:
    """Threat circles as MAV_CMD_NAV_FENCE_CIRCLE_* items (param1 radius), as QGC sends them."""
    return tuple(
        MissionItem(
            seq=seq,
            frame=MavFrame.GLOBAL,
            command=(
                MavCmd.NAV_FENCE_CIRCLE_INCLUSION
                if circle.inclusion
                else MavCmd.NAV_FENCE_CIRCLE_EXCLUSION
            ),
            param1=circle.radius_m,
            latitude_deg=circle.latitude_deg,
            longitude_deg=circle.longitude_deg,
        )
        for seq, circle in enumerate(circles)
    )


def fence_circles(items: Sequence[MissionItem]) -> tuple[FenceCircle, ...]:
    return tuple(
        FenceCircle(
            latitude_deg=item.latitude_deg,
            longitude_deg=item.longitude_deg,
            radius_m=item.param1,
            inclusion=item.command == MavCmd.NAV_FENCE_CIRCLE_INCLUSION,
        )
        for item in items
        if item.command in FENCE_CIRCLES
    )


def check_sendable(items: Sequence[MissionItem], *, what: str = "mission") -> None:
    """Refuse, before anything goes out, items MISSION_ITEM_INT cannot carry."""
    for index, item in enumerate(items):
        if item.seq != index:
            raise UserError(f"expected seq {index}, found {item.seq}", field=f"{what} item {index}")
        try:
            item_fields(item)
        except ValueError as exc:
            raise UserError(str(exc), field=f"{what} item {index}") from exc


# ---------------------------------------------------------------------------------------
# Whole operations.


@dataclass(frozen=True, kw_only=True)
class UploadReport:
    items: int
    attempts: int
    verified: bool
    fence: str  # "none", "uploaded", "verified", or why it was skipped
    notes: tuple[str, ...] = ()

    def summary(self) -> str:
        checked = ", verified" if self.verified else " (not verified)"
        tries = f" in {self.attempts} attempts" if self.attempts > 1 else ""
        fence = "" if self.fence == "none" else f"; geofence {self.fence}"
        return f"uploaded {self.items} mission items{checked}{tries}{fence}"


def _send_list(
    link: Link,
    items: Sequence[MissionItem],
    *,
    mission_type: int,
    timing: Timing,
    verify: bool,
    vehicle_home_at_0: bool,
    progress: Progress | None,
    notes: list[str],
) -> int:
    """Upload (and read back) one list within `timing.attempts` attempts; returns how many
    it took. A timeout or mismatch in the upload restarts it from MISSION_COUNT; a timeout
    in the read-back repeats only the read-back. Every attempt fails at its first silent
    step, so a dead link costs at most `worst_case_s`."""
    last: TransferError | None = None
    uploaded = False
    for attempt in range(1, timing.attempts + 1):
        try:
            if not uploaded:
                upload_items(
                    link, items, mission_type=mission_type, timing=timing, progress=progress
                )
                uploaded = True
            if verify:
                log.info("verifying the %s: reading it back", _list_name(mission_type))
                got = download_items(link, mission_type=mission_type, timing=timing)
                differences = compare_items(items, got, vehicle_home_at_0=vehicle_home_at_0)
                if differences:
                    uploaded = False
                    raise VerifyMismatch(differences, mission_type)
                log.info("verified the %s: %d items match", _list_name(mission_type), len(got))
            return attempt
        except (TransferTimeout, VerifyMismatch) as exc:
            last = exc
            notes.append(f"attempt {attempt}: {exc}")
            if attempt < timing.attempts:
                again = "the read-back" if uploaded else "the upload"
                log.info("attempt %d failed (%s); repeating %s", attempt, exc, again)
    assert last is not None
    if isinstance(last, VerifyMismatch):
        raise last
    raise TransferTimeout(f"{last} (gave up after {timing.attempts} attempts)") from last


def _download_with_restarts(
    link: Link, *, mission_type: int, timing: Timing, progress: Progress | None = None
) -> tuple[MissionItem, ...]:
    last: TransferTimeout | None = None
    for attempt in range(1, timing.attempts + 1):
        try:
            return download_items(link, mission_type=mission_type, timing=timing, progress=progress)
        except TransferTimeout as exc:
            last = exc
            if attempt < timing.attempts:
                log.info("download attempt %d failed (%s); starting again", attempt, exc)
    assert last is not None
    raise TransferTimeout(f"{last} (gave up after {timing.attempts} attempts)") from last


def upload_mission(
    link: Link,
    mission: Mission,
    *,
    timing: Timing = Timing(),
    verify: bool = True,
    progress: Progress | None = None,
) -> UploadReport:
    """Upload the mission, then its threat circles as a geofence where the vehicle takes
    one (MAV_MISSION_UNSUPPORTED for the fence is reported, not fatal)."""
    check_sendable(mission.items)
    fence = fence_items(mission.fence_circles)
    check_sendable(fence, what="geofence")
    home_at_0 = mission.firmware == Firmware.ARDUPILOT
    notes: list[str] = []
    attempts = _send_list(
        link,
        mission.items,
        mission_type=MissionType.MISSION,
        timing=timing,
        verify=verify,
        vehicle_home_at_0=home_at_0,
        progress=progress,
        notes=notes,
    )
    fence_state = "none"
    if fence:
        try:
            _send_list(
                link,
                fence,
                mission_type=MissionType.FENCE,
                timing=timing,
                verify=verify,
                vehicle_home_at_0=False,
                progress=None,
                notes=notes,
            )
            fence_state = "verified" if verify else "uploaded"
        except MissionRefused as exc:
            if exc.result != MissionResult.UNSUPPORTED:
                raise _fence_failed(exc, verify) from exc
            fence_state = "skipped: the vehicle does not take one (MAV_MISSION_UNSUPPORTED)"
            log.info("geofence %s", fence_state)
        except TransferError as exc:
            raise _fence_failed(exc, verify) from exc
    return UploadReport(
        items=len(mission.items),
        attempts=attempts,
        verified=verify,
        fence=fence_state,
        notes=tuple(notes),
    )


def _fence_failed(exc: TransferError, verify: bool) -> TransferError:
    # The mission itself is on the vehicle; say so, so nobody uploads it again blindly.
    done = "uploaded and verified" if verify else "uploaded"
    return TransferError(f"the mission was {done}, but the geofence was not: {exc}")


def download_mission(
    link: Link,
    *,
    firmware: Firmware,
    timing: Timing = Timing(),
    progress: Progress | None = None,
) -> Mission:
    """The vehicle's mission (and geofence circles, where it keeps them) as a `Mission`.

    ArduPilot: seq 0 is the vehicle's home and becomes `planned_home`. PX4: the first
    item with a position stands in for home, since the mission does not carry one.
    """
    items = _download_with_restarts(
        link, mission_type=MissionType.MISSION, timing=timing, progress=progress
    )
    circles: tuple[FenceCircle, ...] = ()
    # Many vehicles keep no geofence list; the mission is what was asked for.
    with contextlib.suppress(MissionRefused, TransferTimeout):
        circles = fence_circles(download_items(link, mission_type=MissionType.FENCE, timing=timing))
    if not items and firmware == Firmware.ARDUPILOT:
        raise TransferError("the vehicle holds no mission (MISSION_COUNT 0)")
    home = _home_of(items, firmware)
    return Mission(items=items, planned_home=home, firmware=firmware, fence_circles=circles)


def _home_of(items: Sequence[MissionItem], firmware: Firmware) -> HomePosition:
    candidates = items[:1] if firmware == Firmware.ARDUPILOT else items
    for item in candidates:
        if item.latitude_deg or item.longitude_deg:
            return HomePosition(
                latitude_deg=item.latitude_deg,
                longitude_deg=item.longitude_deg,
                altitude_m=item.altitude_m,
            )
    return HomePosition(latitude_deg=0.0, longitude_deg=0.0, altitude_m=0.0)
