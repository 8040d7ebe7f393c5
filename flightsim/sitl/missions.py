"""The vehicle side of the mission protocol as ArduPlane serves it: several ground stations,
one upload at a time, every item checked as it arrives and kept as ArduPlane stores it,
home at seq 0, and no uploads before the mission library is up.

It knows who sent each message, by (system, component): an upload belongs to the station
that started it, and another station's MISSION_COUNT (or CLEAR_ALL) is refused with
MAV_MISSION_DENIED while it runs, as is a new read of the list (MISSION_REQUEST_LIST, from
anyone), as ArduPilot's MissionItemProtocol does. The lists
change only when an upload completes: until then the previous mission stays whole. What
an item becomes once stored is `flightsim.sitl.storage`'s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from flightsim.sitl.storage import (
    FENCE_MAX_ITEMS,
    check_fence,
    check_fence_item,
    check_mission_item,
    stored_fence_item,
    stored_home,
    stored_mission_item,
)
from flightsim.sitl.telemetry import StatusText
from mission_planner.link.mavlink import (
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionItemMessage,
    MissionMessage,
    MissionRequest,
    MissionRequestList,
    MissionResult,
    MissionType,
)
from mission_planner.link.transfer import Timing
from mission_planner.mission.model import GLOBAL_FRAMES, MavCmd, MavFrame, MissionItem

Sender = tuple[int, int]  # (system id, component id)
Reply = tuple[MissionMessage | StatusText, Sender]
BROADCAST: Sender = (0, 0)

# Seq 0 before home is set: AP::ahrs().get_home() is a zeroed Location.
UNSET_HOME = MissionItem(seq=0, frame=MavFrame.GLOBAL, command=MavCmd.NAV_WAYPOINT)
RALLY_COMMANDS = frozenset({MavCmd.NAV_RALLY_POINT})


def _ack(result: MissionResult, mission_type: int, to: Sender) -> list[Reply]:
    return [(MissionAck(result=result, mission_type=mission_type), to)]


def check_item(item: MissionItem, mission_type: int) -> MissionResult:
    """MAV_MISSION_ACCEPTED, or the MAV_MISSION_RESULT refusing `item` in that list."""
    if mission_type == MissionType.MISSION:
        return check_mission_item(item)
    if mission_type == MissionType.FENCE:
        return check_fence_item(item)
    if item.command not in RALLY_COMMANDS:
        return MissionResult.UNSUPPORTED
    if item.frame not in GLOBAL_FRAMES:
        return MissionResult.UNSUPPORTED_FRAME
    if not (math.isfinite(item.latitude_deg) and abs(item.latitude_deg) <= 90.0):
        return MissionResult.INVALID_PARAM5_X
    if not (math.isfinite(item.longitude_deg) and abs(item.longitude_deg) <= 180.0):
        return MissionResult.INVALID_PARAM6_Y
    return MissionResult.ACCEPTED


def _jump_target_bad(item: MissionItem, count: int) -> bool:
    """MissionItemProtocol_Waypoints: a DO_JUMP to seq 0 or past the upload is an error."""
    target = stored_mission_item(item).param1
    return item.command == MavCmd.DO_JUMP and (target == 0 or target >= count)


@dataclass(kw_only=True)
class _Upload:
    owner: Sender
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    deadline: float = 0.0
    requests: int = 0  # requests for the item awaited, re-requests included


class VehicleMissions:
    """Mission, geofence and rally lists, and the protocol that changes them.

    `handle` and `poll` return the replies, each with the station to address it to.
    `version` counts committed changes of the mission list, so the vehicle can tell a new
    mission from the one it is flying. Until `ready` (ArduPlane's mission.init(), after
    the gyros are calibrated) the mission takes no items; until `set_home`, seq 0 is the
    zeroed home ArduPilot answers before it has one. `running` (the mission is being
    flown in AUTO) refuses MISSION_CLEAR_ALL, as AP_Mission::clear() does.
    """

    def __init__(
        self,
        *,
        home: MissionItem | None,
        timing: Timing | None = None,
        capacity: int = 700,
        ready: bool = True,
    ) -> None:
        self.timing = timing or Timing()
        self.capacity = capacity
        self.ready = ready
        self.running = False
        self.home = stored_home(home) if home is not None else UNSET_HOME
        self.lists: dict[int, tuple[MissionItem, ...]] = {
            MissionType.MISSION: (self.home,),
            MissionType.FENCE: (),
            MissionType.RALLY: (),
        }
        self.version = 0
        self.refused = 0  # uploads and clears refused because another station's ran
        self._upload: _Upload | None = None

    @property
    def mission(self) -> tuple[MissionItem, ...]:
        return self.lists[MissionType.MISSION]

    @property
    def fence(self) -> tuple[MissionItem, ...]:
        return self.lists[MissionType.FENCE]

    @property
    def uploading(self) -> Sender | None:
        return self._upload.owner if self._upload is not None else None

    def set_home(self, home: MissionItem) -> None:
        """Home is set (the vehicle's own, whatever was uploaded at seq 0)."""
        self.home = stored_home(home)
        self.lists[MissionType.MISSION] = (self.home, *self.mission[1:])

    def max_items(self, mission_type: int) -> int:
        """MissionItemProtocol::max_items: 0 for the mission before mission.init(); the
        fence's is what its storage holds."""
        if mission_type == MissionType.MISSION and not self.ready:
            return 0
        if mission_type == MissionType.FENCE:
            return min(self.capacity, FENCE_MAX_ITEMS)
        return self.capacity

    def handle(self, message: MissionMessage, sender: Sender, now: float) -> list[Reply]:
        upload = self._upload
        match message:
            case MissionCount(count=count, mission_type=mt):
                if upload is not None and upload.owner != sender:
                    self.refused += 1
                    return _ack(MissionResult.DENIED, mt, sender)
                self._upload = None  # the owner may restart its own upload
                if mt not in self.lists:
                    return _ack(MissionResult.UNSUPPORTED, mt, sender)
                if count > self.max_items(mt):
                    # MissionItemProtocol::handle_mission_count, with its warning
                    text = f"Only {self.max_items(mt)} items are supported"
                    warning = StatusText(severity=mavlink.MAV_SEVERITY_WARNING, text=text)
                    return [*_ack(MissionResult.NO_SPACE, mt, sender), (warning, BROADCAST)]
                if count == 0:
                    if mt == MissionType.MISSION and self.running:
                        return _ack(MissionResult.ERROR, mt, sender)
                    self._commit(mt, ())
                    return _ack(MissionResult.ACCEPTED, mt, sender)
                self._upload = _Upload(owner=sender, mission_type=mt, count=count)
                return [self._request(now)]
            case MissionItemMessage(item=item, mission_type=mt):
                if upload is None or upload.owner != sender or mt != upload.mission_type:
                    return []  # a stray, a late repeat, or another station's: not mixed in
                expected = len(upload.items)
                if item.seq < expected:
                    return []  # a duplicate; silence re-requests what is still missing
                if item.seq > expected:
                    return _ack(MissionResult.INVALID_SEQUENCE, mt, sender)
                result = check_item(item, mt)
                jump = mt == MissionType.MISSION and result == MissionResult.ACCEPTED
                if jump and _jump_target_bad(item, upload.count):
                    result = MissionResult.ERROR
                if result != MissionResult.ACCEPTED:
                    self._upload = None
                    return _ack(result, mt, sender)
                upload.items.append(item)
                if len(upload.items) < upload.count:
                    upload.requests = 0
                    return [self._request(now)]
                self._upload = None
                items = tuple(upload.items)
                if mt == MissionType.FENCE:
                    verdict = check_fence(items)
                    if verdict != MissionResult.ACCEPTED:
                        return _ack(verdict, mt, sender)
                self._commit(mt, items)
                return _ack(MissionResult.ACCEPTED, mt, sender)
            case MissionAck(mission_type=mt):
                if upload is not None and upload.owner == sender and mt == upload.mission_type:
                    self._upload = None  # the station gave up (QGC cancels with an ACK)
                return []
            case MissionRequestList(mission_type=mt):
                if upload is not None and upload.mission_type == mt:
                    return _ack(MissionResult.DENIED, mt, sender)  # being replaced
                if mt not in self.lists:
                    return _ack(MissionResult.UNSUPPORTED, mt, sender)
                return [(MissionCount(count=len(self.lists[mt]), mission_type=mt), sender)]
            case MissionRequest(seq=seq, mission_type=mt):
                held = self.lists.get(mt)
                if held is None:
                    return _ack(MissionResult.UNSUPPORTED, mt, sender)
                if seq >= len(held):
                    return _ack(MissionResult.INVALID_SEQUENCE, mt, sender)
                return [(MissionItemMessage(item=held[seq], mission_type=mt), sender)]
            case MissionClearAll(mission_type=mt):
                if upload is not None and upload.owner != sender:
                    self.refused += 1
                    return _ack(MissionResult.DENIED, mt, sender)
                if mt != MissionType.ALL and mt not in self.lists:
                    return _ack(MissionResult.UNSUPPORTED, mt, sender)
                if self.running and mt in (MissionType.MISSION, MissionType.ALL):
                    return _ack(MissionResult.ERROR, mt, sender)
                for t in self.lists:
                    if mt in (t, MissionType.ALL):
                        self._commit(t, ())
                return _ack(MissionResult.ACCEPTED, mt, sender)
        return []

    @property
    def next_poll(self) -> float:
        """When `poll` next has something to do (a re-request or a cancel): a simulator
        stepping in lockstep advances its clock to it; math.inf with no upload running."""
        return self._upload.deadline if self._upload is not None else math.inf

    def poll(self, now: float) -> list[Reply]:
        """Re-request on silence; give the upload up (OPERATION_CANCELLED) once the
        retries are spent, keeping the lists as they were."""
        upload = self._upload
        if upload is None or now < upload.deadline:
            return []
        if upload.requests > self.timing.retries:
            self._upload = None
            ack = MissionAck(
                result=MissionResult.OPERATION_CANCELLED, mission_type=upload.mission_type
            )
            return [(ack, upload.owner)]
        return [self._request(now)]

    def _request(self, now: float) -> Reply:
        upload = self._upload
        assert upload is not None
        upload.requests += 1
        upload.deadline = now + self.timing.item_timeout_s
        request = MissionRequest(seq=len(upload.items), mission_type=upload.mission_type)
        return (request, upload.owner)

    def _commit(self, mission_type: int, items: Sequence[MissionItem]) -> None:
        """Keep `items` as ArduPlane stores them."""
        if mission_type == MissionType.MISSION:
            # ArduPilot answers seq 0 with its own home, whatever was uploaded there.
            items = (self.home, *(stored_mission_item(item) for item in items[1:]))
            self.version += 1
        elif mission_type == MissionType.FENCE:
            items = tuple(stored_fence_item(item) for item in items)
        self.lists[mission_type] = tuple(items)
