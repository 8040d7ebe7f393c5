"""The vehicle side of the mission protocol as ArduPilot serves it: several ground stations,
one upload at a time, every item checked as it arrives, home kept at seq 0.

It knows who sent each message: an upload belongs to the station that started it, and
another station's MISSION_COUNT (or CLEAR_ALL) is refused with MAV_MISSION_DENIED while it
runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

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
Reply = tuple[MissionMessage, Sender]


def _ack(result: MissionResult, mission_type: int, to: Sender) -> list[Reply]:
    return [(MissionAck(result=result, mission_type=mission_type), to)]


# Commands with a position: their frame must be a global one.
NAV_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TURNS,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_LOITER_TO_ALT,
        MavCmd.NAV_SPLINE_WAYPOINT,
    }
)
# Commands without one: MAV_FRAME_MISSION or any global frame (ArduPilot ignores it).
OTHER_COMMANDS = frozenset(
    {
        MavCmd.NAV_RETURN_TO_LAUNCH,
        MavCmd.NAV_DELAY,
        MavCmd.CONDITION_DELAY,
        MavCmd.CONDITION_CHANGE_ALT,
        MavCmd.CONDITION_DISTANCE,
        MavCmd.CONDITION_YAW,
        MavCmd.DO_SET_MODE,
        MavCmd.DO_JUMP,
        MavCmd.DO_CHANGE_SPEED,
        MavCmd.DO_SET_HOME,
        MavCmd.DO_SET_RELAY,
        MavCmd.DO_SET_SERVO,
        MavCmd.DO_LAND_START,
        MavCmd.DO_SET_ROI,
        MavCmd.DO_SET_ROI_LOCATION,
        MavCmd.DO_DIGICAM_CONTROL,
        MavCmd.DO_MOUNT_CONTROL,
        MavCmd.DO_SET_CAM_TRIGG_DIST,
        MavCmd.DO_FENCE_ENABLE,
        MavCmd.DO_PARACHUTE,
        MavCmd.DO_GRIPPER,
        MavCmd.DO_AUTOTUNE_ENABLE,
        MavCmd.IMAGE_START_CAPTURE,
        MavCmd.IMAGE_STOP_CAPTURE,
        MavCmd.VIDEO_START_CAPTURE,
        MavCmd.VIDEO_STOP_CAPTURE,
    }
)
FENCE_COMMANDS = frozenset(
    {
        MavCmd.NAV_FENCE_RETURN_POINT,
        MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        MavCmd.NAV_FENCE_CIRCLE_INCLUSION,
        MavCmd.NAV_FENCE_CIRCLE_EXCLUSION,
    }
)
RALLY_COMMANDS = frozenset({MavCmd.NAV_RALLY_POINT})


def check_item(item: MissionItem, mission_type: int) -> MissionResult:
    """MAV_MISSION_ACCEPTED, or the MAV_MISSION_RESULT refusing `item` in that list."""
    if mission_type == MissionType.MISSION:
        positioned = item.command in NAV_COMMANDS
        if not positioned and item.command not in OTHER_COMMANDS:
            return MissionResult.UNSUPPORTED
    else:
        allowed = FENCE_COMMANDS if mission_type == MissionType.FENCE else RALLY_COMMANDS
        if item.command not in allowed:
            return MissionResult.UNSUPPORTED
        positioned = True
    if positioned:
        if item.frame not in GLOBAL_FRAMES:
            return MissionResult.UNSUPPORTED_FRAME
        if not (math.isfinite(item.latitude_deg) and abs(item.latitude_deg) <= 90.0):
            return MissionResult.INVALID_PARAM5_X
        if not (math.isfinite(item.longitude_deg) and abs(item.longitude_deg) <= 180.0):
            return MissionResult.INVALID_PARAM6_Y
    elif item.frame != MavFrame.MISSION and item.frame not in GLOBAL_FRAMES:
        return MissionResult.UNSUPPORTED_FRAME
    return MissionResult.ACCEPTED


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
    mission from the one it is flying.
    """

    def __init__(
        self, *, home: MissionItem, timing: Timing | None = None, capacity: int = 700
    ) -> None:
        self.timing = timing or Timing()
        self.capacity = capacity
        self.home = replace(home, seq=0)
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
    def uploading(self) -> Sender | None:
        return self._upload.owner if self._upload is not None else None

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
                if count > self.capacity:
                    return _ack(MissionResult.NO_SPACE, mt, sender)
                if count == 0:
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
                home = mt == MissionType.MISSION and item.seq == 0  # replaced by ours anyway
                result = MissionResult.ACCEPTED if home else check_item(item, mt)
                if result != MissionResult.ACCEPTED:
                    self._upload = None
                    return _ack(result, mt, sender)
                upload.items.append(item)
                if len(upload.items) < upload.count:
                    upload.requests = 0
                    return [self._request(now)]
                self._upload = None
                self._commit(mt, tuple(upload.items))
                return _ack(MissionResult.ACCEPTED, mt, sender)
            case MissionAck(mission_type=mt):
                if upload is not None and upload.owner == sender and mt == upload.mission_type:
                    self._upload = None  # the station gave up (QGC cancels with an ACK)
                return []
            case MissionRequestList(mission_type=mt):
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
                for t in self.lists:
                    if mt in (t, MissionType.ALL):
                        self._commit(t, ())
                return _ack(MissionResult.ACCEPTED, mt, sender)
        return []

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
        if mission_type == MissionType.MISSION:
            # ArduPilot keeps its own home at seq 0 whatever was uploaded there.
            items = (self.home, *items[1:])
            self.version += 1
        self.lists[mission_type] = tuple(items)
