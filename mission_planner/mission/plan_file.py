"""`plan.json`: the planner's result as the JSON document scripts and later stages read."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from mission_planner.errors import MissionFileError
from mission_planner.fileio import write_json_atomic
from mission_planner.path.flyable import CheckReport, SmoothPath
from mission_planner.planning.planner import PlanResult

# Keys the stages after planning rely on (the rest is for people and scripts).
REQUIRED_KEYS = ("waypoints_enu_m", "scenario_spec")


def plan_to_json(
    result: PlanResult, smooth: SmoothPath | None = None, checks: CheckReport | None = None
) -> dict[str, Any]:
    """The plan as plain JSON data (metres, degrees, SI units throughout), with the smoothed
    path and the constraint checks when given."""
    scenario = result.scenario
    s = scenario.scale
    vehicle = scenario.vehicle.model_dump()
    vehicle["turn_radius_min_m"] = scenario.vehicle.turn_radius_min_m
    document: dict[str, Any] = {
        "scenario": scenario.name,
        "scenario_file": scenario.source,
        "algorithm": result.algorithm,
        "seed": result.seed,
        "settings": result.settings.model_dump(),
        "cost": result.cost,
        "cost_terms": result.cost_terms,
        "feasible": result.feasible,
        "violation": result.violation,
        "violations": result.violations,
        "message": result.message,
        "evaluations": result.evaluations,
        "generations": result.generations,
        "history": list(result.history),
        "history_violation": list(result.history_violation),
        "history_evaluations": list(result.history_evaluations),
        "waypoints_enu_m": result.waypoints_enu_m.tolist(),
        "waypoints_geo": result.waypoints_geo.tolist(),
        "threats_enu_m": [
            {
                "center_m": [t.center[0] * s, t.center[1] * s],
                "radius_m": t.radius * s,
                "level": t.level,
            }
            for t in scenario.threats
        ],
        "vehicle": vehicle,
        "frame": {
            "latitude_deg": scenario.frame.home.latitude_deg,
            "longitude_deg": scenario.frame.home.longitude_deg,
            "altitude_m": scenario.frame.home.altitude_m,
            "metres_per_unit": s,
        },
        "wall_time_s": result.wall_time_s,
        "scenario_spec": scenario.model_dump(mode="json"),
    }
    if smooth is not None:
        document["turn_radius_min_m"] = smooth.turn_radius_min_m
        document["path_enu_m"] = smooth.points_enu_m.tolist()
        document["path_curvature_1_m"] = smooth.curvature_1_m.tolist()
        document["path_altitude_profile"] = smooth.altitude_profile
    if checks is not None:
        document["checks_passed"] = checks.passed
        document["checks"] = checks.to_json()
    return document


def write_plan_json(plan: dict[str, Any], out_dir: str | Path) -> Path:
    return write_json_atomic(Path(out_dir) / "plan.json", plan)


def read_plan_json(path: str | Path) -> dict[str, Any]:
    """Read a plan.json written by `uavplan plan`; a bad file names what is wrong with it."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise MissionFileError(f"cannot read plan: {exc.strerror}", path=source) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(
            f"line {exc.lineno}, column {exc.colno}: invalid JSON: {exc.msg}", path=source
        ) from None
    if not isinstance(data, dict):
        raise MissionFileError("expected a JSON object written by 'uavplan plan'", path=source)
    for key in REQUIRED_KEYS:
        if key not in data:
            raise MissionFileError("required key is missing", path=source, field=key)
    points = data["waypoints_enu_m"]
    if (
        not isinstance(points, list)
        or len(points) < 2
        or not all(
            isinstance(p, list)
            and len(p) == 3
            and all(isinstance(v, int | float) and math.isfinite(v) for v in p)
            for p in points
        )
    ):
        raise MissionFileError(
            "expected a list of at least two [x, y, z] number triples",
            path=source,
            field="waypoints_enu_m",
        )
    return data
