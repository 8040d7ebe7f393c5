"""Plan -> Mission: the MAVLink items an autopilot flies to follow a planned path.

Home, an optional NAV_TAKEOFF, DO_CHANGE_SPEED to the cruise speed, one NAV_WAYPOINT per
planned waypoint (start, interior waypoints, goal), then the scenario's end behaviour.
Each interior waypoint's acceptance radius is the fillet's tangent length R·tan(Δψ/2):
an ArduPlane-style autopilot then starts its turn where the smoothed path's arc starts.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mission_planner.errors import MissionFileError, ScenarioError
from mission_planner.mission.formats import qgc_plan, wpl
from mission_planner.mission.model import (
    FenceCircle,
    Firmware,
    HomePosition,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
    home_item,
)
from mission_planner.planning.scenario import Scenario, parse_scenario, section_error
from mission_planner.planning.terrain import Terrain

AltitudeFrame = Literal["relative", "amsl", "terrain"]
MAV_FRAME_OF: dict[str, MavFrame] = {
    "relative": MavFrame.GLOBAL_RELATIVE_ALT,
    "amsl": MavFrame.GLOBAL,
    "terrain": MavFrame.GLOBAL_TERRAIN_ALT,
}
# ArduPilot stores a waypoint's acceptance radius in one byte (AP_Mission packs it with the
# pass-by distance into p1), so anything above 255 m would be cut on upload.
ARDUPILOT_MAX_ACCEPTANCE_M = 255.0
LOITER_RADIUS_FACTOR = 1.2  # default loiter radius / R_min: leaves bank for wind
SPEED_TYPE_AIRSPEED = 0.0
THROTTLE_NO_CHANGE = -1.0

Positive = Annotated[float, Field(gt=0)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TakeoffSpec(_Model):
    enabled: bool = True
    altitude_m: Positive | None = Field(
        default=None, description="height above home; default: the start's height above home"
    )
    pitch_deg: Annotated[float, Field(ge=0, le=45)] = 15.0


class LoiterEnd(_Model):
    behaviour: Literal["loiter"] = "loiter"
    radius_m: Positive | None = Field(
        default=None, description=f"default {LOITER_RADIUS_FACTOR} x R_min"
    )
    turns: Positive | None = Field(default=None, description="None loiters until told otherwise")
    clockwise: bool = True


class RtlEnd(_Model):
    behaviour: Literal["rtl"]


class LandEnd(_Model):
    """Landing at home: DO_LAND_START, an approach waypoint, NAV_LAND."""

    behaviour: Literal["land"]
    approach_distance_m: Positive = 1500.0
    approach_altitude_m: Positive = 80.0
    heading_deg: Annotated[float, Field(ge=0, lt=360)] | None = Field(
        default=None, description="course flown on final; default: from the goal towards home"
    )


class MissionSpec(_Model):
    """The scenario's `mission:` section."""

    takeoff: TakeoffSpec = TakeoffSpec()
    end: Annotated[LoiterEnd | RtlEnd | LandEnd, Field(discriminator="behaviour")] = LoiterEnd()
    altitude_frame: AltitudeFrame = "relative"
    fence: bool = True
    acceptance_radius_m: Annotated[float, Field(gt=0)] | None = Field(
        default=None, description="one acceptance radius for every waypoint instead of the fillet's"
    )
    firmware: Firmware = Firmware.ARDUPILOT


def mission_spec(scenario: Scenario) -> MissionSpec:
    """Validate `scenario.mission`; a bad field raises `file: mission.field: problem`."""
    try:
        return MissionSpec.model_validate(scenario.mission)
    except ValidationError as exc:
        first = exc.errors()[0]
        # Drop the union tag pydantic puts in the path (end.land.x -> end.x).
        loc = tuple(
            part
            for i, part in enumerate(first["loc"])
            if not (i == 1 and first["loc"][0] == "end" and part in ("loiter", "rtl", "land"))
        )
        raise section_error(exc, source=scenario.source, section="mission", loc=loc) from None


def fillet_acceptance_radii_m(
    waypoints_enu_m: ArrayLike, turn_radius_m: float, *, firmware: Firmware
) -> list[float]:
    """Acceptance radius per waypoint: R·tan(Δψ/2) at interior corners, whole metres.

    That is where the fillet of radius R leaves the incoming leg, so an autopilot that
    switches waypoints within the acceptance radius starts turning where the smoothed
    path does. Start and goal have no fillet: 0 leaves the autopilot's default. Interior
    radii are at least 1 m (0 would mean "default") and at most 255 m for ArduPilot.
    """
    p = np.asarray(waypoints_enu_m, dtype=float)[:, :2]
    radii = [0.0] * len(p)
    for i in range(1, len(p) - 1):
        a, b = p[i] - p[i - 1], p[i + 1] - p[i]
        if not (np.any(a) and np.any(b)):
            turn = 0.0  # a repeated point: no heading change to fillet
        else:
            turn = math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b))
        radius = max(1.0, round(turn_radius_m * math.tan(turn / 2)))
        if firmware is Firmware.ARDUPILOT:
            radius = min(radius, ARDUPILOT_MAX_ACCEPTANCE_M)
        radii[i] = float(radius)
    return radii


class _Altitudes:
    """AMSL altitude at a local point -> the number the chosen MAV_FRAME expects."""

    def __init__(self, scenario: Scenario, frame: AltitudeFrame):
        self.frame = frame
        self.home_m = scenario.frame.home.altitude_m
        self.terrain = Terrain.of(scenario)

    def __call__(self, x_m: float, y_m: float, z_amsl_m: float) -> float:
        if self.frame == "relative":
            return z_amsl_m - self.home_m
        if self.frame == "amsl":
            return z_amsl_m
        return z_amsl_m - float(self.terrain(x_m, y_m))


def build_mission_from(
    scenario: Scenario,
    waypoints_enu_m: ArrayLike,
    *,
    frame: AltitudeFrame | None = None,
    firmware: Firmware | str | None = None,
    fence: bool | None = None,
    turn_radius_min_m: float | None = None,
) -> Mission:
    """The mission for a path given as waypoints [x, y, z_amsl] m, start through goal.

    `frame`, `firmware` and `fence` default to the scenario's `mission:` section.
    """
    spec = mission_spec(scenario)
    frame = frame or spec.altitude_frame
    if frame not in MAV_FRAME_OF:
        raise MissionFileError(
            f"unknown altitude frame {frame!r}: expected relative, amsl or terrain"
        )
    flavour = Firmware(firmware) if firmware is not None else spec.firmware
    with_fence = spec.fence if fence is None else fence
    points = np.asarray(waypoints_enu_m, dtype=float)
    if (
        points.ndim != 2
        or points.shape[1] != 3
        or len(points) < 2
        or not np.all(np.isfinite(points))
    ):
        raise MissionFileError("waypoints must be at least two finite [x, y, z] points")
    radius_m = turn_radius_min_m or scenario.vehicle.turn_radius_min_m
    geo = scenario.frame.geo
    home = HomePosition(
        latitude_deg=geo.latitude_deg, longitude_deg=geo.longitude_deg, altitude_m=geo.altitude_m
    )
    altitude = _Altitudes(scenario, frame)
    mav_frame = MAV_FRAME_OF[frame]
    body: list[dict[str, Any]] = []

    def at(x: float, y: float, z: float) -> dict[str, float]:
        lat, lon, _ = geo.to_geodetic([x, y, z])
        return {"latitude_deg": lat, "longitude_deg": lon, "altitude_m": altitude(x, y, z)}

    if spec.takeoff.enabled:
        height = spec.takeoff.altitude_m or points[0, 2] - home.altitude_m
        if height <= 0:
            raise ScenarioError(
                f"the start is not above home ({height:g} m): give the take-off height",
                path=scenario.source or "<scenario>",
                field="mission.takeoff.altitude_m",
            )
        body.append(
            {
                "frame": mav_frame,
                "command": MavCmd.NAV_TAKEOFF,
                "param1": spec.takeoff.pitch_deg,
                **at(0.0, 0.0, home.altitude_m + height),
            }
        )
    body.append(
        {
            "frame": MavFrame.MISSION,
            "command": MavCmd.DO_CHANGE_SPEED,
            "param1": SPEED_TYPE_AIRSPEED,
            "param2": scenario.vehicle.cruise_speed_m_s,
            "param3": THROTTLE_NO_CHANGE,
        }
    )
    if spec.acceptance_radius_m is not None:
        radii = [spec.acceptance_radius_m] * len(points)
    else:
        radii = fillet_acceptance_radii_m(points, radius_m, firmware=flavour)
    for (x, y, z), accept in zip(points, radii, strict=True):
        body.append(
            {
                "frame": mav_frame,
                "command": MavCmd.NAV_WAYPOINT,
                "param2": accept,  # acceptance radius; param3 0 = fly through, no pass-by
                **at(x, y, z),
            }
        )
    body.extend(_end_items(scenario, spec, points, radius_m, mav_frame, at))

    items = [home_item(home)] if flavour is Firmware.ARDUPILOT else []
    for fields in body:
        items.append(MissionItem(seq=len(items), current=not items, **fields))
    fences: tuple[FenceCircle, ...] = ()
    if with_fence:
        fences = tuple(
            _fence(scenario, threat_index) for threat_index in range(len(scenario.threats))
        )
    return Mission(items=tuple(items), planned_home=home, firmware=flavour, fence_circles=fences)


def _fence(scenario: Scenario, index: int) -> FenceCircle:
    # The fence is the threat circle itself: the clearance margin is the planner's
    # buffer inside which the aircraft may still stray in wind, not a no-fly zone.
    threat = scenario.threats[index]
    s = scenario.scale
    lat, lon, _ = scenario.frame.geo.to_geodetic([threat.center[0] * s, threat.center[1] * s, 0.0])
    return FenceCircle(latitude_deg=lat, longitude_deg=lon, radius_m=threat.radius * s)


def _end_items(
    scenario: Scenario,
    spec: MissionSpec,
    points: NDArray[np.float64],
    radius_m: float,
    mav_frame: MavFrame,
    at: Any,
) -> list[dict[str, Any]]:
    end = spec.end
    gx, gy, gz = points[-1]
    if isinstance(end, LoiterEnd):
        loiter_m = float(round(end.radius_m or LOITER_RADIUS_FACTOR * radius_m))
        signed = loiter_m if end.clockwise else -loiter_m
        if end.turns is None:
            return [
                {
                    "frame": mav_frame,
                    "command": MavCmd.NAV_LOITER_UNLIM,
                    "param3": signed,
                    **at(gx, gy, gz),
                }
            ]
        return [
            {
                "frame": mav_frame,
                "command": MavCmd.NAV_LOITER_TURNS,
                "param1": end.turns,
                "param3": signed,
                **at(gx, gy, gz),
            }
        ]
    if isinstance(end, RtlEnd):
        return [{"frame": MavFrame.MISSION, "command": MavCmd.NAV_RETURN_TO_LAUNCH}]
    glide_deg = math.degrees(math.atan2(end.approach_altitude_m, end.approach_distance_m))
    if glide_deg > scenario.vehicle.max_dive_deg:
        raise ScenarioError(
            f"the approach descends at {glide_deg:.1f} deg, steeper than vehicle.max_dive_deg "
            f"({scenario.vehicle.max_dive_deg:g} deg): lower it or lengthen approach_distance_m",
            path=scenario.source or "<scenario>",
            field="mission.end.approach_altitude_m",
        )
    home_z = scenario.frame.home.altitude_m
    if end.heading_deg is None:
        dx, dy = -gx, -gy  # from the goal towards home (the landing point)
        norm = math.hypot(dx, dy) or 1.0
        ux, uy = dx / norm, dy / norm
    else:
        ux, uy = math.sin(math.radians(end.heading_deg)), math.cos(math.radians(end.heading_deg))
    ax, ay = -ux * end.approach_distance_m, -uy * end.approach_distance_m
    approach = at(ax, ay, home_z + end.approach_altitude_m)
    return [
        {"frame": mav_frame, "command": MavCmd.DO_LAND_START, **approach},
        {"frame": mav_frame, "command": MavCmd.NAV_WAYPOINT, **approach},
        {"frame": mav_frame, "command": MavCmd.NAV_LAND, **at(0.0, 0.0, home_z)},
    ]


def _waypoints_of(plan: dict[str, Any], source: str) -> NDArray[np.float64]:
    if "waypoints_enu_m" not in plan:
        raise MissionFileError("required key is missing", path=source, field="waypoints_enu_m")
    raw = plan["waypoints_enu_m"]
    if not isinstance(raw, list) or len(raw) < 2:
        raise MissionFileError(
            "expected a list of at least two [x, y, z] points (start and goal)",
            path=source,
            field="waypoints_enu_m",
        )
    for i, point in enumerate(raw):
        ok = isinstance(point, list) and len(point) == 3
        ok = ok and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in point
        )
        if not ok:
            raise MissionFileError(
                f"expected [x, y, z] finite numbers in metres, found {point!r}",
                path=source,
                field=f"waypoints_enu_m[{i}]",
            )
    return np.asarray(raw, dtype=float)


def scenario_of(plan: dict[str, Any], *, source: str = "<plan>") -> Scenario:
    """The Scenario stored in a plan's `scenario_spec`."""
    if not isinstance(plan, dict):
        raise MissionFileError("expected a JSON object at the top level", path=source)
    if "scenario_spec" not in plan:
        raise MissionFileError("required key is missing", path=source, field="scenario_spec")
    return parse_scenario(plan["scenario_spec"], source=f"{source} (scenario_spec)")


def build_mission(
    plan: dict[str, Any],
    *,
    frame: AltitudeFrame | None = None,
    firmware: Firmware | str | None = None,
    fence: bool | None = None,
    source: str = "<plan>",
) -> Mission:
    """The mission for a plan dict as `uavplan plan` writes it to plan.json."""
    scenario = scenario_of(plan, source=source)
    turn = plan.get("turn_radius_min_m")
    return build_mission_from(
        scenario,
        _waypoints_of(plan, source),
        frame=frame,
        firmware=firmware,
        fence=fence,
        turn_radius_min_m=float(turn) if isinstance(turn, int | float) and turn > 0 else None,
    )


def write_plan_outputs(
    plan: dict[str, Any], out_dir: str | os.PathLike[str], *, source: str = "plan.json"
) -> tuple[Path, Path]:
    """Write DIR/mission.plan and DIR/mission.waypoints with the scenario's settings."""
    mission = build_mission(plan, source=source)
    out = Path(out_dir)
    return (
        qgc_plan.write_plan(mission, out / "mission.plan"),
        wpl.write_waypoints(mission, out / "mission.waypoints"),
    )


__all__: Sequence[str] = (
    "LandEnd",
    "LoiterEnd",
    "MissionSpec",
    "RtlEnd",
    "TakeoffSpec",
    "build_mission",
    "build_mission_from",
    "fillet_acceptance_radii_m",
    "mission_spec",
    "scenario_of",
    "write_plan_outputs",
)
