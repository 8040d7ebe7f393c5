"""The MAVLink mission protocol over a `Link`, ground-station side: upload, download, clear
and verify. (The vehicle side is the SITL vehicle's: flightsim/sitl/missions.py.)

Timing follows QGroundControl's PlanManager: 1500 ms while waiting for the vehicle,
250 ms while we request an item, 5 retries; on top of that a whole transfer is restarted
(`attempts`) when the vehicle falls silent or the read-back does not match. Verify
compares the read-back with what the vehicle's firmware keeps of what was sent
(`VerifyRules`: ArduPilot's, PX4's, or MAVLink's own).
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from types import SimpleNamespace
from typing import Any, ClassVar, Protocol

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as _dialect  # enum values only

from mission_planner.errors import InputError
from mission_planner.firmware import Firmware, ardupilot, profile_of, px4
from mission_planner.firmware.ardupilot import (
    AP_FENCE_MAX_VERTICES,
    AP_FENCE_STORAGE_BYTES,
    polygon_runs,
)
from mission_planner.firmware.ardupilot import fence_bytes as ardupilot_fence_bytes
from mission_planner.firmware.storage import (
    AS_SENT,
    FENCE_CIRCLES,
    FENCE_POLYGONS,
    Keep,
    Kept,
    f32,
    frame_class,
    store,
)
from mission_planner.link import protocol
from mission_planner.link.clock import Clock, Timing
from mission_planner.link.errors import (
    FenceRefused,
    MalformedFence,
    MissionRefused,
    ProtocolViolation,
    Result,
    TransferCancelled,
    TransferError,
    TransferTimeout,
    UploadUnconfirmed,
    VerifyMismatch,
    list_name,
)
from mission_planner.link.mavlink import (
    Link,
    MissionMessage,
    MissionResult,
    MissionType,
    item_fields,
    item_from_fields,
)
from mission_planner.link.protocol import Partial, Progress
from mission_planner.mission.model import (
    FenceCircle,
    FencePolygon,
    HomePosition,
    MavAutopilot,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
    command_name,
    frame_name,
    has_position,
)

log = logging.getLogger(__name__)
# What ArduPilot keeps of an item and of a fence is its profile's
# (mission_planner.firmware.ardupilot); the ground side checks a fence by it before an upload.


class Readiness(Protocol):
    """Whether the vehicle is up, from its heartbeats; `session.py` has the one in use."""

    def starting(self) -> str | None:
        """The state (e.g. 'BOOT') the vehicle is starting up in, or None once it is up."""
        ...

    def wait_until_ready(self, refused: MissionRefused | None = None) -> None:
        """Return once the vehicle is up (after a refusal, at least one heartbeat later);
        raise `VehicleNotReady`, naming why, when the ready wait runs out."""
        ...


# What a vehicle that is still starting up answers to MISSION_COUNT (ArduPilot: NO_SPACE
# before its storage is there, DENIED while it cannot take an upload).
_NOT_YET = (MissionResult.NO_SPACE, MissionResult.DENIED)


# ---------------------------------------------------------------------------------------
# One transfer, GCS side.


def upload_items(
    link: Link,
    items: Sequence[MissionItem],
    *,
    mission_type: int = MissionType.MISSION,
    timing: Timing = Timing(),
    progress: Progress | None = None,
    read_back: bool = False,
) -> None:
    """Upload `items` once: MISSION_COUNT, answer each request, end on MISSION_ACK
    (`protocol.Upload`, which says when it fails)."""
    machine = protocol.Upload(
        items, mission_type=mission_type, timing=timing, progress=progress, read_back=read_back
    )
    protocol.run(link, machine)


def download_items(
    link: Link,
    *,
    mission_type: int = MissionType.MISSION,
    timing: Timing = Timing(),
    progress: Progress | None = None,
    partial: Partial | None = None,
    until: float | None = None,
) -> tuple[MissionItem, ...]:
    """Download the vehicle's list once: MISSION_REQUEST_LIST, MISSION_COUNT, a request per
    item, then our MISSION_ACK (`protocol.Download`). `until` (in `link.clock`) ends the
    attempt; `partial` keeps what arrived."""
    machine = protocol.Download(
        mission_type=mission_type, timing=timing, progress=progress, partial=partial, until=until
    )
    return protocol.run(link, machine)


def clear(link: Link, *, mission_type: int = MissionType.ALL, timing: Timing = Timing()) -> None:
    """MISSION_CLEAR_ALL, resent until the vehicle acknowledges it (`protocol.Clear`)."""
    protocol.run(link, protocol.Clear(mission_type=mission_type, timing=timing))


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
            log.info("the %s was not cleared: %s", list_name(mission_type), exc)
            continue
        cleared.append(list_name(mission_type))
    return tuple(cleared)


# ---------------------------------------------------------------------------------------
# Verify: what each autopilot keeps of an item.
#
# A vehicle does not keep MISSION_ITEM_INT as it arrived: each firmware converts it into
# records of its own and builds a new message from them when asked. So verify compares a
# read-back field by field with two things: what was sent (at MAVLink's precision) and
# what the vehicle's firmware keeps of it (its profile's packer, mission_planner.firmware,
# whose rules also say how close a match must be). Either is a match; anything else is a
# difference, named by item and field. docs/upload.md ("Verify") gives the reasons.


@dataclass(frozen=True)
class _Field:
    """One field of one item: the value sent and the values the firmware may read back,
    compared within the tolerance of the firmware's rule for it (`keep`)."""

    name: str
    sent: float
    kept: tuple[float, ...]
    keep: Keep = AS_SENT
    exact: bool = False
    show: Callable[[float], str] = lambda v: _number(v)

    def matches(self, got: float) -> bool:
        return any(self._same(want, got) for want in (self.sent, *self.kept))

    def _same(self, want: float, got: float) -> bool:
        if math.isnan(want) or math.isnan(got):
            return math.isnan(want) and math.isnan(got)
        if self.exact or want == got:
            return want == got
        if self.keep.angle:
            return abs((want - got + 180.0) % 360.0 - 180.0) <= self.keep.angle_tol_deg
        if math.isinf(want) or math.isinf(got):
            return False
        ulp = float(np.spacing(np.float32(max(abs(want), abs(got)))))
        return abs(want - got) <= self.keep.ulps * ulp

    def difference(self, got: float, firmware: str) -> str:
        """`name sent != got`, and what the firmware keeps where that is not what was sent."""
        # What the vehicle should hold, where that is what was sent at float32 precision
        # (ArduPilot's 1089.58 for the 1089.5800171 that made it keep 1089.58).
        same = [kept for kept in self.kept if self._same(self.sent, kept)]
        text = f"{self.name} {self.show(same[0] if same else self.sent)} != {self.show(got)}"
        if not self.kept:
            return f"{text} ({firmware} cannot store {self.show(self.sent)}: {self.keep.how})"
        if not any(self._same(self.sent, kept) for kept in self.kept):
            kept = " or ".join(self.show(k) for k in self.kept)
            return f"{text} ({firmware} keeps {kept}: {self.keep.how})"
        return text


def _number(value: float) -> str:
    """A float32 value as its shortest text (1089.57, 37.5, nan)."""
    if math.isnan(value) or math.isinf(value):
        return str(value)
    return np.format_float_positional(np.float32(value), unique=True, trim="-")


def _wire(item: MissionItem) -> dict[str, Any]:
    """`item` as MISSION_ITEM_INT carries it: x and y integers, params and z float32."""
    fields = item_fields(item)
    for name in ("param1", "param2", "param3", "param4", "z"):
        fields[name] = f32(fields[name])
    return fields


@dataclass(frozen=True, kw_only=True)
class VerifyRules:
    """Generic MAVLink: a vehicle keeps what MISSION_ITEM_INT carries (int32 1e-7 degrees,
    float32 z and params). The subclasses say what ArduPilot and PX4 keep of it.

    `home_at_0`: seq 0 of the mission is home (ArduPilot's numbering), which the vehicle
    replaces with its own; that item only has to exist."""

    home_at_0: bool = False
    firmware: ClassVar[str] = "the MAVLink protocol"

    def carries_position(self, command: int) -> bool:
        """Whether x, y and z of `command` are a position, so its frame matters; the
        frame of any other command is not compared."""
        return has_position(command)

    def kept(self, item: MissionItem, mission_type: int) -> Kept:
        """What the vehicle keeps of `item`, sent in `mission_type`'s list: its firmware
        profile's packer (`mission_planner.firmware`), or MISSION_ITEM_INT as sent."""
        return Kept()

    def stored(self, item: MissionItem, mission_type: int) -> MissionItem:
        """`item` as the vehicle reads it back: the packer (`firmware.storage.store`) over
        `item` as MISSION_ITEM_INT carries it. Our SITL and the tests' peers keep items
        through this, so they store what verify expects."""
        fields = store(self.kept(item, mission_type), _wire(item))
        return item_from_fields(SimpleNamespace(**fields))

    def to_send(self, item: MissionItem, mission_type: int) -> MissionItem:
        """`item` as it should go out to this firmware (ArduPilot: see its class)."""
        return item

    def as_downloaded(self, item: MissionItem, mission_type: int) -> MissionItem:
        """A read-back item as a file should keep it (ArduPilot: whole centimetres)."""
        return item

    def check_fence_items(self, items: Sequence[MissionItem]) -> None:
        """Raise `FenceRefused` for fence `items` (from `fence_items`) this firmware would
        refuse; what every firmware refuses is `check_fence`'s, before any connection."""

    def differences(
        self, sent: Sequence[MissionItem], got: Sequence[MissionItem], *, mission_type: int
    ) -> list[str]:
        """How the read-back `got` differs from `sent`: one line per item that differs,
        naming the item and its fields; empty when the vehicle holds what was sent."""
        what = list_name(mission_type)
        found: list[str] = []
        if len(sent) != len(got):
            found.append(f"the vehicle holds {len(got)} {what} items, {len(sent)} were uploaded")
        for index, (mine, theirs) in enumerate(zip(sent, got, strict=False)):
            if self.home_at_0 and index == 0 and mission_type == MissionType.MISSION:
                continue  # the vehicle's own home
            fields = self._item_differences(mine, theirs, mission_type)
            if fields:
                found.append(f"item {mine.seq}: {', '.join(fields[:3])}")
        return found

    def _item_differences(
        self, sent: MissionItem, got: MissionItem, mission_type: int
    ) -> list[str]:
        if got.seq != sent.seq:
            return [f"seq {sent.seq} != {got.seq}"]
        if got.command != sent.command:
            return [f"command {command_name(sent.command)} != {command_name(got.command)}"]
        theirs = _wire(got)
        theirs["frame"] = frame_class(got.frame)
        return [
            field.difference(theirs[key], self.firmware)
            for key, field in self._fields(sent, mission_type)
            if not field.matches(theirs[key])
        ]

    def _fields(self, sent: MissionItem, mission_type: int) -> Iterator[tuple[str, _Field]]:
        """(wire field name, what verify accepts there) for each compared field of `sent`."""
        kept = self.kept(sent, mission_type)
        mine = _wire(sent)
        position = self.carries_position(sent.command)
        if position:
            frame = float(frame_class(sent.frame))
            back = frame if kept.frame is None else float(frame_class(kept.frame))
            how = Keep(how="the frame its altitude reads back in")
            yield "frame", _Field("frame", frame, (back,), how, exact=True, show=_frame_text)
        sent_ac = float(sent.autocontinue)
        back = sent_ac if kept.autocontinue is None else float(kept.autocontinue)
        how = Keep(how="it reads back that way whatever is sent")
        yield "autocontinue", _Field("autocontinue", sent_ac, (back,), how, exact=True)
        for i, keep in enumerate(kept.params, start=1):
            key = f"param{i}"
            value = mine[key]
            yield key, _Field(key, value, keep.values(value), keep)
        # A fence vertex or centre is a place whatever the firmware keeps of its frame.
        fence = mission_type == MissionType.FENCE
        place = position or (fence and sent.command in POSITION_COMMANDS)
        degrees = place and sent.frame != MavFrame.MISSION
        show = _degrees_text if degrees else _int_text
        for key, name, keep in (("x", "latitude_deg", kept.x), ("y", "longitude_deg", kept.y)):
            value = mine[key]
            label = name if degrees else key
            yield key, _Field(label, value, keep.values(value), keep, exact=True, show=show)
        label = "altitude_m" if position else "z"
        yield "z", _Field(label, mine["z"], kept.z.values(mine["z"]), kept.z)


def _frame_text(frame: float) -> str:
    return frame_name(int(frame))


def _int_text(value: float) -> str:
    return str(int(value))


def _degrees_text(raw: float) -> str:
    return f"{raw / 1e7:.7f}"


# -- ArduPilot --------------------------------------------------------------------------
_FIXED_WING_TYPES = frozenset(
    int(getattr(_dialect, name))
    for name in dir(_dialect)
    if name == "MAV_TYPE_FIXED_WING" or name.startswith("MAV_TYPE_VTOL_")
)


@dataclass(frozen=True, kw_only=True)
class ArduPilotRules(VerifyRules):
    """ArduPilot (AP_Mission): positions in whole centimetres, params packed into small
    integers per command, frame 0 for commands without a position, autocontinue always
    1; fence items keep only command, param1 and position, rally points whole metres.
    `fixed_wing`: ArduPlane, whose NAV_WAYPOINT keeps other params than Copter's."""

    fixed_wing: bool = True
    fence_storage_bytes: int = AP_FENCE_STORAGE_BYTES
    firmware: ClassVar[str] = ardupilot.PROFILE.name

    def carries_position(self, command: int) -> bool:
        return command in ardupilot.LOCATION_COMMANDS

    def check_fence_items(self, items: Sequence[MissionItem]) -> None:
        """What MissionItemProtocol_Fence and AC_PolyFence_loader refuse of a fence that
        every firmware takes: a vertex count above 255 (INVALID_PARAM1: it is a byte), and
        a fence larger than the fence storage (MAV_MISSION_NO_SPACE beyond
        `fence_storage_bytes` / 8 items, else MAV_MISSION_ERROR, "Fence exceeds storage
        size", after the last item)."""
        for index, polygon in enumerate(polygon_runs(items)):
            if len(polygon) > AP_FENCE_MAX_VERTICES:
                raise FenceRefused(
                    f"{len(polygon)} vertices: ArduPilot keeps a polygon's vertex count in a "
                    f"byte, so a polygon has at most {AP_FENCE_MAX_VERTICES} (it answers "
                    "MAV_MISSION_INVALID_PARAM1); split it",
                    field=f"geofence polygon {index}",
                )
        need = ardupilot_fence_bytes(items)
        if need > self.fence_storage_bytes:
            circles = sum(item.command in FENCE_CIRCLES for item in items)
            polygons = polygon_runs(items)
            vertices = sum(len(run) for run in polygons)
            raise FenceRefused(
                f"{fence_shapes(circles, len(polygons), vertices)} need "
                f"{need} bytes of ArduPilot's fence storage, and it holds "
                f"{self.fence_storage_bytes} (AC_PolyFence_loader: 4 bytes, then 2 per "
                "polygon and 8 per vertex, 13 per circle; the vehicle would refuse the fence "
                'with MAV_MISSION_NO_SPACE or "Fence exceeds storage size"); use fewer '
                "vertices",
                field="geofence",
            )

    def kept(self, item: MissionItem, mission_type: int) -> Kept:
        return ardupilot.PROFILE.kept(
            item.command, item.frame, mission_type, fixed_wing=self.fixed_wing
        )

    def to_send(self, item: MissionItem, mission_type: int) -> MissionItem:
        """The altitude of a position sent as the float32 that ArduPilot's truncation
        (int32(z * 100.0f)) turns into the centimetre nearest to it. Sent as it is, a
        float32 just below a whole centimetre (most are: 1089.58 is 1089.5799560546875)
        loses that centimetre, and a downloaded mission uploaded again loses another."""
        if mission_type != MissionType.MISSION or item.command not in ardupilot.LOCATION_COMMANDS:
            return item
        z = item.altitude_m
        if not math.isfinite(z) or abs(z) >= ardupilot.LOCATION_ALT_MAX_M:  # refused anyway
            return item
        return replace(item, altitude_m=ardupilot_altitude(z))

    def as_downloaded(self, item: MissionItem, mission_type: int) -> MissionItem:
        """The altitude ArduPilot holds, in whole centimetres, rather than the float32
        (alt * 0.01f) that carried it; a command without a position in MAV_FRAME_MISSION,
        where ArduPilot's frame 0 only stands for "none" (and PX4 would refuse frame 0)."""
        if mission_type != MissionType.MISSION:
            return item
        if item.command not in ardupilot.LOCATION_COMMANDS:
            if item.frame != MavFrame.GLOBAL:
                return item
            raw = item_fields(item)  # x and y as sent, kept as the plain integers they are
            return replace(
                item,
                frame=MavFrame.MISSION,
                latitude_deg=float(raw["x"]),
                longitude_deg=float(raw["y"]),
            )
        z = item.altitude_m
        if not item.is_global or not math.isfinite(z):
            return item
        return replace(item, altitude_m=round(z * 100.0) / 100.0)


def ardupilot_altitude(altitude_m: float) -> float:
    """The float32 to send for `altitude_m` so that ArduPilot keeps the centimetre nearest
    to it: the float32 closest to that centimetre on the far side from zero, since
    ArduPilot truncates `z * 100` toward zero (in float32, or exactly; both land there)."""
    centimetres = math.floor(abs(altitude_m) * 100.0 + 0.5)
    away = np.float32(math.inf)
    value = np.float32(centimetres / 100.0)
    while float(value) * 100.0 < centimetres:  # exact: a float32 times 100 fits a double
        value = np.nextafter(value, away)
    return math.copysign(float(value), altitude_m)


# -- PX4 --------------------------------------------------------------------------------
# What PX4 keeps of an item is its profile's (mission_planner.firmware.px4).


@dataclass(frozen=True, kw_only=True)
class Px4Rules(VerifyRules):
    """PX4 (dataman mission_item_s): positions as double degrees and float32 altitude,
    exact; the params each command with a position keeps (yaw in radians), and all four of
    a MAV_FRAME_MISSION item; geofence items come back in MAV_FRAME_GLOBAL_INT with
    autocontinue 0."""

    firmware: ClassVar[str] = px4.PROFILE.name

    def kept(self, item: MissionItem, mission_type: int) -> Kept:
        return px4.PROFILE.kept(item.command, item.frame, mission_type, fixed_wing=True)


def verify_rules(
    *, autopilot: int | None, mav_type: int | None, numbering: Firmware
) -> VerifyRules:
    """The rules for a vehicle whose heartbeat says `autopilot` (a MAV_AUTOPILOT) and
    `mav_type`, uploaded in `numbering`: ArduPilot's, PX4's, else MAVLink's own."""
    home_at_0 = profile_of(numbering).home_at_0
    if autopilot == MavAutopilot.ARDUPILOTMEGA:
        fixed_wing = mav_type is None or mav_type in _FIXED_WING_TYPES
        return ArduPilotRules(home_at_0=home_at_0, fixed_wing=fixed_wing)
    if autopilot == MavAutopilot.PX4:
        return Px4Rules(home_at_0=home_at_0)
    return VerifyRules(home_at_0=home_at_0)


def compare_items(
    sent: Sequence[MissionItem],
    got: Sequence[MissionItem],
    rules: VerifyRules,
    *,
    mission_type: int = MissionType.MISSION,
) -> list[str]:
    """How `got` (a download) differs from `sent` by `rules` (the vehicle's firmware)."""
    return rules.differences(sent, got, mission_type=mission_type)


# ---------------------------------------------------------------------------------------
# Converting.


def fence_shapes(circles: int, polygons: int, vertices: int) -> str:
    """`N geofence circles and M polygons (K vertices)`, for people."""

    def count(n: int, one: str, many: str) -> str:
        return f"{n} {one if n == 1 else many}"

    return (
        f"{count(circles, 'geofence circle', 'geofence circles')} and "
        f"{count(polygons, 'polygon', 'polygons')} ({count(vertices, 'vertex', 'vertices')})"
    )


def fence_items(
    circles: Sequence[FenceCircle], polygons: Sequence[FencePolygon] = ()
) -> tuple[MissionItem, ...]:
    """The geofence as MAVLink fence items, in QGroundControl's order (GeoFenceManager::
    sendToVehicle): each polygon as one MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION (or
    _EXCLUSION) item per vertex, param1 its polygon's vertex count, the ring not closed
    (the first vertex is not repeated); then each circle as a MAV_CMD_NAV_FENCE_CIRCLE_*
    item, param1 its radius."""
    items: list[MissionItem] = []
    for polygon in polygons:
        command = (
            MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION
            if polygon.inclusion
            else MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        )
        for latitude_deg, longitude_deg in polygon.vertices:
            items.append(
                MissionItem(
                    seq=len(items),
                    frame=MavFrame.GLOBAL,
                    command=command,
                    param1=float(len(polygon.vertices)),
                    latitude_deg=latitude_deg,
                    longitude_deg=longitude_deg,
                )
            )
    for circle in circles:
        items.append(
            MissionItem(
                seq=len(items),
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
        )
    return tuple(items)


def mission_fence_items(mission: Mission) -> tuple[MissionItem, ...]:
    """`mission`'s geofence (its polygons, then its circles) as fence items."""
    return fence_items(mission.fence_circles, mission.fence_polygons)


def mission_rally_items(mission: Mission) -> tuple[MissionItem, ...]:
    """`mission`'s rally points as NAV_RALLY_POINT items, altitudes above home, as
    QGroundControl's RallyPointController sends them."""
    return tuple(
        MissionItem(
            seq=seq,
            frame=MavFrame.GLOBAL_RELATIVE_ALT,
            command=MavCmd.NAV_RALLY_POINT,
            autocontinue=False,
            latitude_deg=point.latitude_deg,
            longitude_deg=point.longitude_deg,
            altitude_m=point.altitude_m,
        )
        for seq, point in enumerate(mission.rally_points)
    )


def check_fence(mission: Mission) -> None:
    """Refuse, before any connection, a geofence no firmware takes: a polygon of fewer than
    3 vertices (ArduPilot's validate_fence, PX4's geofence check, QGC), a circle whose
    radius is not above 0 (validate_fence: "Non-positive circle radius")."""
    for index, polygon in enumerate(mission.fence_polygons):
        if len(polygon.vertices) < 3:
            raise FenceRefused(
                f"{len(polygon.vertices)} vertices: a polygon needs at least 3",
                field=f"geofence polygon {index}",
            )
    for index, circle in enumerate(mission.fence_circles):
        if not circle.radius_m > 0:
            raise FenceRefused(
                f"radius {circle.radius_m:g} m: a circle's radius must be above 0",
                field=f"geofence circle {index}",
            )
    check_sendable(mission_fence_items(mission), what="geofence")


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


def fence_polygons(items: Sequence[MissionItem]) -> tuple[FencePolygon, ...]:
    """The polygons of a geofence read back: consecutive vertices of one command, as many
    as their param1 says, as QGroundControl's GeoFenceManager rebuilds them. Raises
    `MalformedFence` for a list that is not whole polygons: a count below 3 or that
    changes inside a polygon, a vertex of the other kind, a polygon cut short."""
    polygons: list[FencePolygon] = []
    index = 0
    while index < len(items):
        first = items[index]
        if first.command not in FENCE_POLYGONS:
            index += 1
            continue
        count = first.param1
        if not (math.isfinite(count) and count == int(count) and count >= 3):
            raise MalformedFence(
                f"geofence item {first.seq} starts a polygon of {_number(count)} vertices: "
                "a polygon needs a whole number of at least 3"
            )
        run = items[index : index + int(count)]
        for item in run:
            if item.command != first.command or item.param1 != count:
                raise MalformedFence(
                    f"geofence item {item.seq} ({command_name(item.command)}, count "
                    f"{_number(item.param1)}) is inside the polygon of {int(count)} "
                    f"{command_name(first.command)} vertices that starts at item {first.seq}"
                )
        if len(run) < count:
            raise MalformedFence(
                f"the polygon of {int(count)} vertices that starts at geofence item "
                f"{first.seq} has only {len(run)}: the list ends"
            )
        polygons.append(
            FencePolygon(
                vertices=tuple((item.latitude_deg, item.longitude_deg) for item in run),
                inclusion=first.command == MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            )
        )
        index += len(run)
    return tuple(polygons)


# Commands whose latitude, longitude and altitude are a place to fly to or keep out of:
# the ones ArduPilot stores as a location, and the fence and rally items.
POSITION_COMMANDS = ardupilot.LOCATION_COMMANDS | {
    MavCmd.NAV_FENCE_RETURN_POINT,
    MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    MavCmd.NAV_FENCE_CIRCLE_INCLUSION,
    MavCmd.NAV_FENCE_CIRCLE_EXCLUSION,
    MavCmd.NAV_RALLY_POINT,
}


def check_sendable(items: Sequence[MissionItem], *, what: str = "mission") -> None:
    """Refuse, before anything goes out, items MISSION_ITEM_INT cannot carry, and positions
    no vehicle can fly to: a NaN latitude would travel as 0 (the Gulf of Guinea), a NaN
    altitude as NaN, a latitude of 91 degrees nowhere. NaN params stay allowed: MAVLink
    uses them for "unchanged"."""
    for index, item in enumerate(items):
        where = f"{what} item {index}"
        if item.seq != index:
            raise InputError(f"expected seq {index}, found {item.seq}", field=where)
        if item.command in POSITION_COMMANDS and item.frame != MavFrame.MISSION:
            position = (item.latitude_deg, item.longitude_deg, item.altitude_m)
            if not all(math.isfinite(v) for v in position):
                raise InputError(
                    f"command {item.command} needs a position, found latitude "
                    f"{item.latitude_deg}, longitude {item.longitude_deg}, altitude "
                    f"{item.altitude_m}: not a place to fly to",
                    field=where,
                )
            if abs(item.latitude_deg) > 90 or abs(item.longitude_deg) > 180:
                raise InputError(
                    f"latitude {item.latitude_deg} / longitude {item.longitude_deg} is "
                    "outside -90..90 / -180..180 degrees",
                    field=where,
                )
        try:
            item_fields(item)
        except ValueError as exc:
            raise InputError(str(exc), field=where) from exc


# ---------------------------------------------------------------------------------------
# Whole operations.


@dataclass(frozen=True, kw_only=True)
class UploadReport:
    items: int
    attempts: int
    verified: bool
    fence: str  # "none", "uploaded", "verified", or why it was skipped
    notes: tuple[str, ...] = ()
    fence_circles: int = 0
    fence_polygons: int = 0
    fence_vertices: int = 0  # of the polygons
    rally: str = "none"  # as `fence`, for the rally points
    rally_points: int = 0

    def summary(self) -> str:
        checked = ", verified" if self.verified else " (not verified)"
        tries = f" in {self.attempts} attempts" if self.attempts > 1 else ""
        fence = "" if self.fence == "none" else f"; geofence {self.fence}"
        if self.fence in ("uploaded", "verified"):
            fence += f": {self.fence_shapes()}"
        rally = "" if self.rally == "none" else f"; rally points {self.rally}"
        if self.rally in ("uploaded", "verified"):
            rally += f": {self.rally_points}"
        return f"uploaded {self.items} mission items{checked}{tries}{fence}{rally}"

    def fence_shapes(self) -> str:
        """`N geofence circles and M polygons (K vertices)`."""
        return fence_shapes(self.fence_circles, self.fence_polygons, self.fence_vertices)


class _Heard:
    """A `Link` that counts what went out and what the vehicle sent, so that a failed
    attempt in which the vehicle answered (a lossy link) is told from one in which it did
    not (a dead link), and a give-up can say how much was lost."""

    def __init__(self, inner: Link) -> None:
        self.inner = inner
        self.sent = 0
        self.heard = 0

    @property
    def clock(self) -> Clock:
        return self.inner.clock

    def send(self, message: MissionMessage) -> None:
        self.sent += 1
        self.inner.send(message)

    def receive(self, deadline: float) -> MissionMessage | None:
        message = self.inner.receive(deadline)
        if message is not None:
            self.heard += 1
        return message


class _Attempts:
    """The one retry rule of every transfer of a list (upload, download, verify's
    read-back), whichever way the items go.

    An attempt that failed because messages were lost (`TransferTimeout`: the vehicle
    fell silent, an item did not come, the vehicle cancelled with
    MAV_MISSION_OPERATION_CANCELLED) is started again while the vehicle answers, up to
    the list's total deadline (`Timing.list_budget_s`, which grows with the list);
    `timing.attempts` attempts in which it answered nothing (a dead link), or that the
    caller charges (a read-back of another list), end it. A refusal is not retried here:
    it is never caught. `link` is the counting link every attempt must use."""

    def __init__(self, link: Link, *, mission_type: int, timing: Timing, count: int) -> None:
        self.link = _Heard(link)
        self.what = list_name(mission_type)
        self.timing = timing
        self.count = count  # the list's length as far as known (a download learns it)
        self.clock = link.clock
        self.started = self.clock.now()
        self.extra_s = 0.0  # waited on top of the budget (a vehicle starting up)
        self.attempt = 0
        self.charged = 0
        self.last: TransferError | None = None
        self._before = 0

    @property
    def deadline(self) -> float:
        return self.started + self.extra_s + self.timing.list_budget_s(self.count)

    def start(self) -> int:
        """Begin the next attempt; returns its number (1 for the first)."""
        self.attempt += 1
        self._before = self.link.heard
        return self.attempt

    def failed(self, exc: TransferError, *, charge: bool = False) -> bool:
        """Note a failed attempt; whether another may be made. An attempt costs one of
        `timing.attempts` when `charge` is set or when the vehicle said nothing at all."""
        self.last = exc
        if charge or self.link.heard == self._before:
            self.charged += 1
        return self.charged < self.timing.attempts and self.clock.now() < self.deadline

    def gave_up(self) -> TransferTimeout:
        """The error once every attempt failed: the link lost messages (or carried none
        back), the last attempt's failure, and the counts."""
        last = self.last
        assert last is not None
        sent, heard = self.link.sent, self.link.heard
        if self.charged >= self.timing.attempts:
            why = f"{self.charged} without an answer"
        else:
            why = (
                f"the {self.timing.list_budget_s(self.count):g} s the {self.what} may take ran out"
            )
        cause = "the link lost messages" if heard else "the vehicle never answered"
        return TransferTimeout(
            f"{cause}: {last} (gave up after {self.attempt} attempts: {why}; "
            f"{sent} messages sent, {heard} received)"
        )


class _ListSend:
    """One list's upload and read-back, with restarts; `send` returns how many attempts it
    took.

    A timeout in the upload (or the vehicle cancelling it) restarts it from MISSION_COUNT;
    a timeout in the read-back repeats only the read-back, unless the vehicle cancelled
    the upload it was still receiving (ours, its end lost), which restarts the upload;
    an upload whose final ACK was lost is settled by the read-back. How often, and when
    it gives up, is `_Attempts`'s rule. A read-back of a different list is charged as an
    attempt. Refusals while the vehicle starts up cost no attempt: they wait for it."""

    def __init__(
        self,
        link: Link,
        items: Sequence[MissionItem],
        *,
        mission_type: int,
        timing: Timing,
        verify: bool,
        rules: VerifyRules,
        readiness: Readiness | None,
        progress: Progress | None,
        notes: list[str],
    ) -> None:
        self.items = items
        self.mission_type = mission_type
        self.what = list_name(mission_type)
        self.timing = timing
        self.verify = verify
        self.rules = rules
        self.readiness = readiness
        self.progress = progress
        self.notes = notes
        self.attempts = _Attempts(link, mission_type=mission_type, timing=timing, count=len(items))
        # "upload", then "read-back" (acknowledged) or "unconfirmed" (the ACK was lost)
        self.state = "upload"
        self.partial = Partial()
        self.unconfirmed: UploadUnconfirmed | None = None
        self.charge = False  # whether the failed attempt costs one of `timing.attempts`

    def send(self) -> int:
        attempts = self.attempts
        while True:
            attempt = attempts.start()
            self.charge = False
            try:
                if self.state == "upload":
                    self._upload(attempt)
                if self.verify:
                    self._verify()
                return attempt
            except (TransferTimeout, VerifyMismatch, ProtocolViolation) as exc:
                # A protocol violation is retried too: on a lossy link a stale ack or
                # request from an earlier attempt looks like one, and a new MISSION_COUNT
                # starts over. A vehicle that really does it every time still fails.
                self.notes.append(f"attempt {attempt}: {exc}")
                if not attempts.failed(exc, charge=self.charge):
                    break
                again = "the upload" if self.state == "upload" else "the read-back"
                log.info("attempt %d failed (%s); repeating %s", attempt, exc, again)
        last = attempts.last
        if isinstance(last, VerifyMismatch | ProtocolViolation):
            raise last
        raise attempts.gave_up() from last

    def _upload(self, attempt: int) -> None:
        try:
            self.attempts.extra_s += _upload_when_ready(
                self.attempts.link,
                self.items,
                mission_type=self.mission_type,
                timing=self.timing,
                progress=self.progress,
                readiness=self.readiness,
                read_back=self.verify,
            )
            self.state = "read-back"
        except UploadUnconfirmed as exc:
            log.info("%s: reading the %s back to see whether the vehicle has it", exc, self.what)
            self.notes.append(f"attempt {attempt}: {exc}")
            self.state = "unconfirmed"
            self.unconfirmed = exc
        self.partial = Partial()

    def _read_back(self) -> tuple[MissionItem, ...]:
        what = self.what
        log.info("verifying the %s: reading it back", what)
        try:
            return download_items(
                self.attempts.link, mission_type=self.mission_type, timing=self.timing,
                partial=self.partial, until=self.attempts.deadline,
            )  # fmt: skip
        except TransferCancelled:
            if self.state == "unconfirmed":
                self.state = "upload"  # it gave our upload up: it does not hold the list
            raise
        except MissionRefused as exc:
            if exc.mission_result != MissionResult.DENIED:
                raise
            if self.state == "unconfirmed":
                # ArduPilot refuses reads while it still receives an upload: ours, whose
                # last item it is still waiting for. Start it again.
                self.state = "upload"
                raise TransferTimeout(
                    f"the vehicle refused the read-back (MAV_MISSION_DENIED): it is "
                    f"still receiving an upload of the {what}"
                ) from exc
            raise TransferError(
                f"the vehicle acknowledged the {what}, then refused its read-back "
                "with MAV_MISSION_DENIED: another ground station is uploading to it, "
                f"so the {what} uploaded here is being replaced",
                result=exc.result,
            ) from exc

    def _verify(self) -> None:
        got = self._read_back()
        what, rules = self.what, self.rules
        if type(rules) is not VerifyRules:
            log.info("comparing the %s by what %s keeps of each item", what, rules.firmware)
        differences = compare_items(self.items, got, rules, mission_type=self.mission_type)
        if differences:
            confirmed = self.state == "read-back"
            self.state = "upload"
            # A confirmed list read back different is not the link's fault.
            self.charge = confirmed
            unconfirmed = self.unconfirmed
            if not confirmed and unconfirmed is not None and "acknowledged" in str(unconfirmed):
                # An early ACCEPTED, and the vehicle holds something else: it
                # acknowledged a partial list.
                self.charge = True
                raise ProtocolViolation(str(unconfirmed))
            raise VerifyMismatch(differences, self.mission_type)
        log.info("verified the %s: %d items match", what, len(got))


def _upload_when_ready(
    link: Link,
    items: Sequence[MissionItem],
    *,
    mission_type: int,
    timing: Timing,
    progress: Progress | None,
    readiness: Readiness | None,
    read_back: bool = False,
) -> float:
    """`upload_items`, again after each NO_SPACE or DENIED the vehicle answers while its
    heartbeat says it is still starting up; any other refusal, or one from a vehicle that
    is up (a mission too large for it, another station's upload running), is raised as it
    is. Returns the seconds spent waiting for the vehicle to start."""
    waited = 0.0
    while True:
        try:
            upload_items(
                link, items, mission_type=mission_type, timing=timing, progress=progress,
                read_back=read_back,
            )  # fmt: skip
            return waited
        except MissionRefused as exc:
            state = readiness.starting() if readiness and exc.mission_result in _NOT_YET else None
            if readiness is None or state is None:
                raise
            log.info(
                "the vehicle refused the %s with %s while its heartbeat says %s: it is not "
                "ready yet",
                list_name(mission_type),
                exc.result_name,
                state,
            )
            started = link.clock.now()
            readiness.wait_until_ready(exc)
            waited += link.clock.now() - started


def _download_with_restarts(
    link: Link, *, mission_type: int, timing: Timing, progress: Progress | None = None
) -> tuple[MissionItem, ...]:
    """`download_items` again after each attempt lost to the link (`_Attempts`'s rule);
    the deadline grows with the count once the vehicle gave it."""
    attempts = _Attempts(link, mission_type=mission_type, timing=timing, count=1)
    partial = Partial()
    while True:
        attempt = attempts.start()
        try:
            return download_items(
                attempts.link, mission_type=mission_type, timing=timing, progress=progress,
                partial=partial, until=attempts.deadline,
            )  # fmt: skip
        except TransferTimeout as exc:
            attempts.count = partial.count or 1
            if not attempts.failed(exc):
                break
            log.info("download attempt %d failed (%s); starting again", attempt, exc)
    raise attempts.gave_up() from attempts.last


def upload_mission(
    link: Link,
    mission: Mission,
    *,
    timing: Timing = Timing(),
    verify: bool = True,
    progress: Progress | None = None,
    rules: VerifyRules | None = None,
    readiness: Readiness | None = None,
) -> UploadReport:
    """Upload the mission, then its geofence (polygons and circles, `fence_items`) where
    the vehicle takes one (MAV_MISSION_UNSUPPORTED for the fence is reported, not fatal).
    A fence the firmware would refuse (`check_fence`, `VerifyRules.check_fence_items`)
    raises `FenceRefused` before anything is sent.

    `rules`: what the vehicle's firmware keeps of each item, which verify compares by and
    which shapes what is sent (default: MAVLink's own, with the mission's numbering).
    `readiness`: the vehicle's state, so that a refusal while it starts up is waited out."""
    if rules is None:
        rules = verify_rules(autopilot=None, mav_type=None, numbering=mission.firmware)
    items, fence, rally = _lists_to_send(mission, rules)
    notes: list[str] = []
    attempts = _ListSend(
        link,
        items,
        mission_type=MissionType.MISSION,
        timing=timing,
        verify=verify,
        rules=rules,
        readiness=readiness,
        progress=progress,
        notes=notes,
    ).send()
    fence_state = "none"
    if fence:
        fence_state = _send_optional_list(
            link,
            fence,
            MissionType.FENCE,
            what="geofence",
            skipped="skipped: the vehicle does not take one (MAV_MISSION_UNSUPPORTED)",
            failed=lambda exc: _fence_failed(exc, verify),
            timing=timing,
            verify=verify,
            rules=rules,
            readiness=readiness,
            notes=notes,
        )
    rally_state = "none"
    if rally:
        rally_state = _send_optional_list(
            link,
            rally,
            MissionType.RALLY,
            what="rally points",
            skipped="skipped: the vehicle does not take them (MAV_MISSION_UNSUPPORTED)",
            failed=lambda exc: _rally_failed(exc, verify, fence_state),
            timing=timing,
            verify=verify,
            rules=rules,
            readiness=readiness,
            notes=notes,
        )
    return UploadReport(
        items=len(mission.items),
        attempts=attempts,
        verified=verify,
        fence=fence_state,
        notes=tuple(notes),
        fence_circles=len(mission.fence_circles),
        fence_polygons=len(mission.fence_polygons),
        fence_vertices=sum(len(polygon.vertices) for polygon in mission.fence_polygons),
        rally=rally_state,
        rally_points=len(rally),
    )


def held_mission(mission: Mission) -> Mission:
    """The mission as its firmware will hold it once uploaded: each item as `upload_mission`
    sends it (`VerifyRules.to_send`), stored by the firmware's packer (`VerifyRules.stored`:
    1e-7 degrees, ArduPilot's whole centimetres, the params it keeps) and read back as
    `download_mission` writes it. Home stays the planned one (a vehicle puts its own there).
    What `validate` flies, so that its prediction is of what the vehicle flies.

    An item the firmware could not store (a NaN altitude, a position that is no place, a
    number its field cannot hold) is left as it is: the vehicle would refuse the upload,
    and the flight refuses the item naming what is wrong with it, not its stored remains."""
    profile = profile_of(mission.firmware)
    rules = verify_rules(
        autopilot=profile.autopilot, mav_type=mission.vehicle_type, numbering=mission.firmware
    )
    kept = []
    for item in mission.items:
        if (profile.home_at_0 and item.seq == 0) or not _storable(rules, item):
            kept.append(item)
            continue
        sent = rules.to_send(item, MissionType.MISSION)
        stored = replace(rules.stored(sent, MissionType.MISSION), current=item.current)
        kept.append(rules.as_downloaded(stored, MissionType.MISSION))
    return replace(mission, items=tuple(kept))


def _storable(rules: VerifyRules, item: MissionItem) -> bool:
    """Whether the firmware keeps `item` (every number within what its field holds, a
    position a place), so that what it reads back means what was sent."""
    if has_position(item.command) and not all(
        math.isfinite(v) for v in (item.latitude_deg, item.longitude_deg, item.altitude_m)
    ):
        return False
    try:
        fields = _wire(rules.to_send(item, MissionType.MISSION))
    except ValueError:  # more than a float32 holds: no MISSION_ITEM_INT carries it
        return False
    kept = rules.kept(item, MissionType.MISSION)
    keeps = {f"param{i}": k for i, k in enumerate(kept.params, 1)}
    keeps.update(x=kept.x, y=kept.y, z=kept.z)
    return all(keep.fits(fields[name]) for name, keep in keeps.items())


def _lists_to_send(
    mission: Mission, rules: VerifyRules
) -> tuple[tuple[MissionItem, ...], tuple[MissionItem, ...], tuple[MissionItem, ...]]:
    """The mission, geofence and rally items as `rules` sends them, each checked (bad
    input, or a fence the firmware would refuse) before anything goes out."""
    items = tuple(rules.to_send(item, MissionType.MISSION) for item in mission.items)
    check_sendable(items)
    check_fence(mission)
    fence = tuple(rules.to_send(item, MissionType.FENCE) for item in mission_fence_items(mission))
    check_sendable(fence, what="geofence")
    rules.check_fence_items(fence)
    rally = tuple(rules.to_send(item, MissionType.RALLY) for item in mission_rally_items(mission))
    check_sendable(rally, what="rally points")
    return items, fence, rally


def _send_optional_list(
    link: Link,
    items: Sequence[MissionItem],
    mission_type: int,
    *,
    what: str,
    skipped: str,
    failed: Callable[[TransferError], TransferError],
    timing: Timing,
    verify: bool,
    rules: VerifyRules,
    readiness: Readiness | None,
    notes: list[str],
) -> str:
    """Send the geofence or the rally list after the mission: its state for the report, a
    vehicle that takes no such list (MAV_MISSION_UNSUPPORTED) skipped, any other failure
    raised as `failed` says (the mission is on the vehicle by then)."""
    try:
        _ListSend(
            link,
            items,
            mission_type=mission_type,
            timing=timing,
            verify=verify,
            rules=rules,
            readiness=readiness,
            progress=None,
            notes=notes,
        ).send()
    except MissionRefused as exc:
        if exc.mission_result != MissionResult.UNSUPPORTED:
            raise failed(exc) from exc
        log.info("%s %s", what, skipped)
        return skipped
    except TransferError as exc:
        raise failed(exc) from exc
    return "verified" if verify else "uploaded"


def _fence_failed(exc: TransferError, verify: bool) -> TransferError:
    # The mission itself is on the vehicle; say so, so nobody uploads it again blindly.
    done = "uploaded and verified" if verify else "uploaded"
    return TransferError(
        f"the mission was {done}, but the geofence was not: {exc}", result=exc.result
    )


def _rally_failed(exc: TransferError, verify: bool, fence: str) -> TransferError:
    done = "uploaded and verified" if verify else "uploaded"
    also = f" (geofence {fence})" if fence != "none" else ""
    return TransferError(
        f"the mission was {done}{also}, but the rally points were not: {exc}", result=exc.result
    )


def download_mission(
    link: Link,
    *,
    firmware: Firmware,
    timing: Timing = Timing(),
    progress: Progress | None = None,
    rules: VerifyRules | None = None,
) -> Mission:
    """The vehicle's mission (and geofence polygons and circles, where it keeps them) as
    a `Mission`; a geofence that is not whole polygons raises `MalformedFence`.

    ArduPilot: seq 0 is the vehicle's home and becomes `planned_home`. PX4: the first
    item with a position stands in for home, since the mission does not carry one.
    `rules` (the vehicle's firmware) say how to write what it holds: ArduPilot's
    altitudes in the whole centimetres it keeps.
    """
    rules = rules or VerifyRules()
    items = tuple(
        rules.as_downloaded(item, MissionType.MISSION)
        for item in _download_with_restarts(
            link, mission_type=MissionType.MISSION, timing=timing, progress=progress
        )
    )
    fence: tuple[MissionItem, ...] = ()
    # Many vehicles keep no geofence list; the mission is what was asked for.
    with contextlib.suppress(MissionRefused, TransferTimeout):
        fence = _download_with_restarts(link, mission_type=MissionType.FENCE, timing=timing)
    if not items and profile_of(firmware).home_at_0:  # home is always there
        raise TransferError(
            "the vehicle holds no mission (MISSION_COUNT 0)", result=Result.NO_MISSION
        )
    home = _home_of(items, firmware)
    return Mission(
        items=items,
        planned_home=home,
        firmware=firmware,
        fence_circles=fence_circles(fence),
        fence_polygons=fence_polygons(fence),
    )


def _home_of(items: Sequence[MissionItem], firmware: Firmware) -> HomePosition:
    candidates = items[:1] if profile_of(firmware).home_at_0 else items
    for item in candidates:
        if item.latitude_deg or item.longitude_deg:
            return HomePosition(
                latitude_deg=item.latitude_deg,
                longitude_deg=item.longitude_deg,
                altitude_m=item.altitude_m,
            )
    return HomePosition(latitude_deg=0.0, longitude_deg=0.0, altitude_m=0.0)
