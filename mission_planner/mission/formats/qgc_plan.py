"""QGroundControl `.plan` files (plan version 1, mission version 2): write ours, read anyone's.

Home lives in `plannedHomePosition`, never among the items: for ArduPilot the reader puts
it back at seq 0 and the writer takes it out, as QGroundControl does when it uploads.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from mission_planner.errors import MissionFileError
from mission_planner.fileio import loads_json, read_text_limited, write_text_atomic
from mission_planner.firmware import Firmware, profile_for_autopilot, profile_of
from mission_planner.limits import (
    FLOAT32_MAX,
    MAX_FENCE_ITEMS,
    MAX_MISSION_FILE_BYTES,
    MAX_MISSION_ITEMS,
)
from mission_planner.mission.model import (
    FenceCircle,
    FencePolygon,
    HomePosition,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
    home_item,
)

# QGroundControl's AltMode: how the `Altitude` key relates to the item's frame.
ALT_MODE_MIXED = 0
ALT_MODE_RELATIVE = 1
ALT_MODE_ABSOLUTE = 2
ALT_MODE_CALC_ABOVE_TERRAIN = 3  # frame GLOBAL, AMSL altitude computed from terrain data
ALT_MODE_TERRAIN_FRAME = 4
_ALT_MODE_OF_FRAME = {
    MavFrame.GLOBAL_RELATIVE_ALT: ALT_MODE_RELATIVE,
    MavFrame.GLOBAL: ALT_MODE_ABSOLUTE,
    MavFrame.GLOBAL_TERRAIN_ALT: ALT_MODE_TERRAIN_FRAME,
}
_ALT_KEYS = ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain")


@dataclass(frozen=True, kw_only=True)
class PlanFile:
    """What a `.plan` holds that we can represent, and what we could not.

    `unsupported` names parts left out (complex items): a mission read
    without them is not the mission in the file. `notes` are facts worth telling a reader.
    """

    mission: Mission
    unsupported: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()


# ---------------------------------------------------------------------------- writing


def _json_number(value: float) -> float | None:
    # QGroundControl writes NaN (e.g. "yaw unchanged") as null; JSON has no NaN.
    return None if math.isnan(value) else value


def _cruise_speed_m_s(mission: Mission) -> float:
    for item in mission.items:
        if item.command == MavCmd.DO_CHANGE_SPEED and item.param2 > 0:
            return item.param2
    return 15.0  # QGroundControl's default, used only for its time estimates


def _item_json(item: MissionItem, number: int) -> dict[str, Any]:
    out: dict[str, Any] = {
        "type": "SimpleItem",
        "command": int(item.command),
        "frame": int(item.frame),
        "autoContinue": item.autocontinue,
        "doJumpId": number,
        "params": [
            _json_number(p)
            for p in (*item.params, item.latitude_deg, item.longitude_deg, item.altitude_m)
        ],
    }
    mode = _ALT_MODE_OF_FRAME.get(item.frame)  # type: ignore[call-overload]
    if mode is not None:
        # QGroundControl refuses an item that has some of these keys but not all three.
        out["AltitudeMode"] = mode
        out["Altitude"] = _json_number(item.altitude_m)
        out["AMSLAltAboveTerrain"] = None
    return out


def plan_document(mission: Mission) -> dict[str, Any]:
    """The `.plan` as a JSON-ready dict."""
    body = mission.mission_items
    items = [_item_json(item, number) for number, item in enumerate(body, start=1)]
    modes = {entry["AltitudeMode"] for entry in items if "AltitudeMode" in entry}
    home = mission.planned_home
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "uavplan",
        "mission": {
            "version": 2,
            "firmwareType": profile_of(mission.firmware).autopilot,
            "vehicleType": mission.vehicle_type,
            "cruiseSpeed": _cruise_speed_m_s(mission),
            "hoverSpeed": 5,
            "globalPlanAltitudeMode": modes.pop() if len(modes) == 1 else ALT_MODE_MIXED,
            "plannedHomePosition": [home.latitude_deg, home.longitude_deg, home.altitude_m],
            "items": items,
        },
        "geoFence": {
            "version": 2,
            "circles": [
                {
                    "circle": {
                        "center": [fence.latitude_deg, fence.longitude_deg],
                        "radius": fence.radius_m,
                    },
                    "inclusion": fence.inclusion,
                    "version": 1,
                }
                for fence in mission.fence_circles
            ],
            "polygons": [
                {
                    "inclusion": fence.inclusion,
                    "polygon": [[lat, lon] for lat, lon in fence.vertices],
                    "version": 1,
                }
                for fence in mission.fence_polygons
            ],
        },
        "rallyPoints": {
            "version": 2,
            "points": [
                [p.latitude_deg, p.longitude_deg, p.altitude_m] for p in mission.rally_points
            ],
        },
    }


def format_plan(mission: Mission) -> str:
    # Sorted keys and 4-space indent, as QGroundControl writes them; allow_nan=False
    # guards against a NaN that slipped past _json_number.
    return json.dumps(plan_document(mission), indent=4, sort_keys=True, allow_nan=False) + "\n"


def write_plan(mission: Mission, path: str | os.PathLike[str]) -> Path:
    return write_text_atomic(path, format_plan(mission))


# ---------------------------------------------------------------------------- reading


class _Reader:
    """Typed access to parsed JSON; every error names the file and the key path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, problem: str) -> MissionFileError:
        return MissionFileError(problem, path=self.source, field=where)

    def key(self, obj: dict[str, Any], name: str, where: str) -> Any:
        if name not in obj:
            raise self.fail(f"{where}.{name}" if where else name, "required key is missing")
        return obj[name]

    def mapping(self, value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected an object, found {_kind(value)}")
        return value

    def array(self, value: Any, where: str, length: int | None = None) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(where, f"expected an array, found {_kind(value)}")
        if length is not None and len(value) != length:
            raise self.fail(where, f"expected {length} entries, found {len(value)}")
        return value

    def number(self, value: Any, where: str, *, nullable: bool = False) -> float:
        """A finite number MAVLink's float32 fields can carry (null: NaN, where allowed)."""
        if value is None and nullable:
            return math.nan
        if isinstance(value, bool) or not isinstance(value, int | float):
            expected = "a number or null" if nullable else "a number"
            raise self.fail(where, f"expected {expected}, found {_kind(value)}")
        if isinstance(value, int) and abs(value) > FLOAT32_MAX:
            raise self.fail(where, f"{value!r:.20}... is beyond what MAVLink carries (float32)")
        if not abs(value) <= FLOAT32_MAX:  # inf cannot come from JSON; a 1e39 can
            raise self.fail(where, f"{value:.6g} is beyond what MAVLink carries (float32)")
        return float(value)

    def integer(self, value: Any, where: str, low: int = 0, high: int = 2**31 - 1) -> int:
        """An integer from `low` to `high` (a MAVLink field's range)."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(where, f"expected an integer, found {_kind(value)}")
        if isinstance(value, float) and not value.is_integer():
            raise self.fail(where, f"expected an integer, found {value!r}")
        if not low <= value <= high:
            found = f"{value!r:.20}" + ("..." if len(repr(value)) > 20 else "")
            raise self.fail(where, f"expected an integer from {low} to {high}, found {found}")
        return int(value)

    def boolean(self, value: Any, where: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(where, f"expected true or false, found {_kind(value)}")
        return value


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return repr(value)


def _simple_item(
    r: _Reader, raw: dict[str, Any], where: str, seq: int, notes: list[str]
) -> MissionItem:
    # MAV_CMD is a uint16 on the wire, MAV_FRAME a uint8.
    command = r.integer(r.key(raw, "command", where), f"{where}.command", 0, 65535)
    frame = r.integer(r.key(raw, "frame", where), f"{where}.frame", 0, 255)
    autocontinue = r.boolean(r.key(raw, "autoContinue", where), f"{where}.autoContinue")
    params = r.array(r.key(raw, "params", where), f"{where}.params", length=7)
    values = [r.number(p, f"{where}.params[{i}]", nullable=True) for i, p in enumerate(params)]
    present = [k for k in _ALT_KEYS if k in raw]
    if present and len(present) != len(_ALT_KEYS):
        missing = next(k for k in _ALT_KEYS if k not in raw)
        raise r.fail(
            f"{where}.{missing}",
            f"required key is missing (QGroundControl needs {', '.join(_ALT_KEYS)} "
            f"all together or none of them)",
        )
    altitude = values[6]
    if present:
        mode = r.integer(raw["AltitudeMode"], f"{where}.AltitudeMode", 0, 255)
        above = r.number(raw["Altitude"], f"{where}.Altitude", nullable=True)
        amsl = r.number(raw["AMSLAltAboveTerrain"], f"{where}.AMSLAltAboveTerrain", nullable=True)
        if mode == ALT_MODE_CALC_ABOVE_TERRAIN and math.isnan(altitude):
            # QGroundControl computes the AMSL altitude from its terrain data at upload;
            # without that data, the file holds only the height above terrain.
            altitude = amsl
            if math.isnan(altitude):
                notes.append(
                    f"{where} (seq {seq}): {above:g} m above terrain (AltitudeMode 3) with no AMSL "
                    "altitude computed in the file: altitude unknown (NaN)"
                )
    return MissionItem(
        seq=seq,
        frame=frame,
        command=command,
        param1=values[0],
        param2=values[1],
        param3=values[2],
        param4=values[3],
        latitude_deg=values[4],
        longitude_deg=values[5],
        altitude_m=altitude,
        autocontinue=autocontinue,
        current=seq == 0,
    )


def parse_plan(text: str, *, source: str = "<plan>", firmware: Firmware | None = None) -> PlanFile:
    """Read `.plan` text. `firmware` overrides the file's `firmwareType` numbering."""
    root = loads_json(text, source=source, what=".plan")
    r = _Reader(source)
    r.mapping(root, "(top level)")
    file_type = r.key(root, "fileType", "")
    if file_type != "Plan":
        raise r.fail("fileType", f"expected 'Plan', found {_kind(file_type)}")
    version = r.integer(r.key(root, "version", ""), "version")
    if version != 1:
        raise r.fail("version", f"expected plan version 1, found {version}")
    mission = r.mapping(r.key(root, "mission", ""), "mission")
    mission_version = r.integer(r.key(mission, "version", "mission"), "mission.version")
    if mission_version != 2:
        raise r.fail("mission.version", f"expected mission version 2, found {mission_version}")
    firmware_type = r.integer(
        r.key(mission, "firmwareType", "mission"), "mission.firmwareType", 0, 255
    )
    # Any firmware but those we know (QGC's generic one) numbers its mission as PX4 does.
    profile = profile_for_autopilot(firmware_type) or profile_of(Firmware.PX4)
    file_firmware = profile.firmware
    vehicle_type = r.integer(mission.get("vehicleType", 1), "mission.vehicleType", 0, 255)
    home_raw = r.array(
        r.key(mission, "plannedHomePosition", "mission"), "mission.plannedHomePosition", length=3
    )
    lat, lon, alt = (
        r.number(v, f"mission.plannedHomePosition[{i}]") for i, v in enumerate(home_raw)
    )
    home = HomePosition(latitude_deg=lat, longitude_deg=lon, altitude_m=alt)

    unsupported: list[str] = []
    notes: list[str] = []
    items: list[MissionItem] = [home_item(home)] if profile.home_at_0 else []
    entries = r.array(r.key(mission, "items", "mission"), "mission.items")
    if len(entries) >= MAX_MISSION_ITEMS:  # with home, at most MISSION_COUNT's 65535
        raise r.fail("mission.items", f"{len(entries)} items: more than a mission can hold")
    for index, entry in enumerate(entries):
        where = f"mission.items[{index}]"
        raw = r.mapping(entry, where)
        kind = r.key(raw, "type", where)
        if kind == "SimpleItem":
            items.append(_simple_item(r, raw, where, len(items), notes))
        elif kind == "ComplexItem":
            name = raw.get("complexItemType", "unknown")
            unsupported.append(
                f"{where} is a complex item ({name!r}): uavplan cannot expand it into mission "
                "items; open the plan in QGroundControl and upload it from there"
            )
        else:
            raise r.fail(
                f"{where}.type", f"expected 'SimpleItem' or 'ComplexItem', found {_kind(kind)}"
            )
    if profile.home_at_0:
        items[0] = replace(items[0], current=True)
    fence_polygons: list[FencePolygon] = []
    fences, rally = _fences_and_rally(r, root, unsupported, fence_polygons)
    result = Mission(
        items=tuple(items),
        planned_home=home,
        firmware=file_firmware,
        vehicle_type=vehicle_type,
        fence_circles=fences,
        fence_polygons=tuple(fence_polygons),
        rally_points=rally,
    )
    if firmware is not None:
        result = result.with_firmware(firmware)
    return PlanFile(mission=result, unsupported=tuple(unsupported), notes=tuple(notes))


def _fences_and_rally(
    r: _Reader,
    root: dict[str, Any],
    unsupported: list[str],
    fence_polygons: list[FencePolygon],
) -> tuple[tuple[FenceCircle, ...], tuple[HomePosition, ...]]:
    fences: list[FenceCircle] = []
    if "geoFence" in root:
        fence = r.mapping(root["geoFence"], "geoFence")
        version = r.integer(r.key(fence, "version", "geoFence"), "geoFence.version")
        if version != 2:
            raise r.fail("geoFence.version", f"expected geofence version 2, found {version}")
        circles = r.array(fence.get("circles", []), "geoFence.circles")
        if len(circles) > MAX_FENCE_ITEMS:
            raise r.fail("geoFence.circles", f"{len(circles)} circles: more than {MAX_FENCE_ITEMS}")
        for i, entry in enumerate(circles):
            where = f"geoFence.circles[{i}]"
            raw = r.mapping(entry, where)
            circle = r.mapping(r.key(raw, "circle", where), f"{where}.circle")
            center = r.array(r.key(circle, "center", f"{where}.circle"), f"{where}.circle.center")
            if len(center) not in (2, 3):
                raise r.fail(
                    f"{where}.circle.center", f"expected [lat, lon], found {len(center)} entries"
                )
            radius = r.number(r.key(circle, "radius", f"{where}.circle"), f"{where}.circle.radius")
            fences.append(
                FenceCircle(
                    latitude_deg=r.number(center[0], f"{where}.circle.center[0]"),
                    longitude_deg=r.number(center[1], f"{where}.circle.center[1]"),
                    radius_m=radius,
                    inclusion=r.boolean(r.key(raw, "inclusion", where), f"{where}.inclusion"),
                )
            )
        polygons = r.array(fence.get("polygons", []), "geoFence.polygons")
        if len(polygons) > MAX_FENCE_ITEMS:
            raise r.fail(
                "geoFence.polygons", f"{len(polygons)} polygons: more than {MAX_FENCE_ITEMS}"
            )
        for i, entry in enumerate(polygons):
            where = f"geoFence.polygons[{i}]"
            raw = r.mapping(entry, where)
            ring = r.array(r.key(raw, "polygon", where), f"{where}.polygon")
            vertices = []
            for k, vertex in enumerate(ring):
                pair = r.array(vertex, f"{where}.polygon[{k}]")
                if len(pair) != 2:
                    raise r.fail(f"{where}.polygon[{k}]", "expected [lat, lon]")
                vertices.append(
                    (
                        r.number(pair[0], f"{where}.polygon[{k}][0]"),
                        r.number(pair[1], f"{where}.polygon[{k}][1]"),
                    )
                )
            if len(vertices) < 3:
                raise r.fail(f"{where}.polygon", f"{len(vertices)} vertices: a polygon needs 3")
            fence_polygons.append(
                FencePolygon(
                    vertices=tuple(vertices),
                    inclusion=r.boolean(r.key(raw, "inclusion", where), f"{where}.inclusion"),
                )
            )
    rally: list[HomePosition] = []
    if "rallyPoints" in root:
        points = r.mapping(root["rallyPoints"], "rallyPoints")
        entries = r.array(points.get("points", []), "rallyPoints.points")
        if len(entries) > MAX_FENCE_ITEMS:
            raise r.fail(
                "rallyPoints.points", f"{len(entries)} points: more than {MAX_FENCE_ITEMS}"
            )
        for i, entry in enumerate(entries):
            where = f"rallyPoints.points[{i}]"
            lat, lon, alt = (
                r.number(v, f"{where}[{j}]") for j, v in enumerate(r.array(entry, where, length=3))
            )
            rally.append(HomePosition(latitude_deg=lat, longitude_deg=lon, altitude_m=alt))
    return tuple(fences), tuple(rally)


def read_plan_file(path: str | os.PathLike[str], *, firmware: Firmware | None = None) -> PlanFile:
    text = read_text_limited(path, max_bytes=MAX_MISSION_FILE_BYTES, what=".plan", bom=True)
    return parse_plan(text, source=str(path), firmware=firmware)


def read_plan(path: str | os.PathLike[str], *, firmware: Firmware | None = None) -> Mission:
    """The mission in a `.plan`; refuses a plan with parts it cannot represent."""
    plan = read_plan_file(path, firmware=firmware)
    if plan.unsupported:
        raise MissionFileError("; ".join(plan.unsupported), path=str(path))
    return plan.mission
