"""The path: a planned polyline checked against the vehicle's limits and smoothed into the
fillet path it flies (one fillet geometry, `fillet.py`, for every stage)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mission_planner.lazy import lazy_exports

_NAMES: dict[str, str] = {
    "smooth": "mission_planner.path.stage",
    "check": "mission_planner.path.stage",
    "takeoff": "mission_planner.path.stage",
    "ending": "mission_planner.path.stage",
    "ClimbOut": "mission_planner.path.takeoff",
    "plan_climb_out": "mission_planner.path.takeoff",
    "check_climb_out": "mission_planner.path.takeoff",
    "SpiralClimb": "mission_planner.path.takeoff",
    "plan_takeoff": "mission_planner.path.climb",
    "check_takeoff": "mission_planner.path.climb",
    "plan_descent": "mission_planner.path.descent",
    "check_descent": "mission_planner.path.descent",
    "Ending": "mission_planner.path.ending",
    "choose_ending": "mission_planner.path.ending",
    "check_ending": "mission_planner.path.ending",
    "check_fence_failsafe": "mission_planner.path.ending",
    "smooth_path": "mission_planner.path.flyable",
    "check_path": "mission_planner.path.flyable",
    "check_smoothed": "mission_planner.path.flyable",
    "CheckReport": "mission_planner.path.flyable",
    "CheckEntry": "mission_planner.path.flyable",
    "SmoothPath": "mission_planner.path.fillet",
    "Section": "mission_planner.path.fillet",
    "corners": "mission_planner.path.fillet",
    "tangent_lengths_m": "mission_planner.path.fillet",
    "fillet_path": "mission_planner.path.fillet",
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from mission_planner.path.climb import check_takeoff, plan_takeoff
    from mission_planner.path.descent import check_descent, plan_descent
    from mission_planner.path.ending import (
        Ending,
        check_ending,
        check_fence_failsafe,
        choose_ending,
    )
    from mission_planner.path.fillet import (
        Section,
        SmoothPath,
        corners,
        fillet_path,
        tangent_lengths_m,
    )
    from mission_planner.path.flyable import (
        CheckEntry,
        CheckReport,
        check_path,
        check_smoothed,
        smooth_path,
    )
    from mission_planner.path.stage import check, ending, smooth, takeoff
    from mission_planner.path.takeoff import (
        ClimbOut,
        SpiralClimb,
        check_climb_out,
        plan_climb_out,
    )
