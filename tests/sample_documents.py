"""Whole documents of the run's own files, as a test writes them by hand: each valid for
its model (mission_planner.mission.documents), to be changed key by key."""

from __future__ import annotations

from typing import Any

from mission_planner.world.sections import SimulationSpec

STATS = {"mean": 3.1, "p95": 8.2, "max": 14.9, "samples": 120}


def validation_json(**over: Any) -> dict[str, Any]:
    """A validation.json of a flight that passed, with `over`'s keys in place of its own."""
    document: dict[str, Any] = {
        "format_version": 1,
        "passed": True,
        "failures": [],
        "cross_track_error_m": {**STATS, "straight": STATS, "turns": STATS},
        "altitude_error_m": {"mean": 4.0, "max": 11.0},
        "threat_exposure": {
            "planned_cost": 1.0,
            "flown_cost": 1.2,
            "seconds_inside": 0.0,
            "max_penetration_m": 0.0,
            "min_clearance_m": 250.0,
        },
        "zone_exposure": {
            "seconds_inside": 0.0,
            "max_penetration_m": 0.0,
            "zones_entered": [],
            "zones": [],
        },
        "min_agl_m": 500.0,
        "required_min_agl_m": 100.0,
        "fence_breaches": 0,
        "guidance": "arduplane",
        "takeoff_heading_deg": None,
        "phases": [],
        "ending": None,
        "waypoints_reached": 1,
        "waypoints_total": 1,
        "waypoints": [{"index": 0, "seq": 1, "reached": True, "time_s": 3.0}],
        "completed": True,
        "crash": None,
        "sim_time_s": 100.0,
        "wall_time_s": 2.0,
        "realtime_factor": 50.0,
        "simulation": SimulationSpec().model_dump(mode="json"),
    }
    return {**document, **over}
