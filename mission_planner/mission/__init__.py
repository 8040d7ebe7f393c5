"""The mission: MAVLink mission items built from a plan, their files (.plan, .waypoints)
and plan.json, the typed hand-over from planning; the models of the run's other JSON files
(validation.json, batch.json)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mission_planner.lazy import lazy_exports

_NAMES: dict[str, str] = {
    "Mission": "mission_planner.mission.model",
    "MissionItem": "mission_planner.mission.model",
    "HomePosition": "mission_planner.mission.model",
    "FenceCircle": "mission_planner.mission.model",
    "MavCmd": "mission_planner.mission.model",
    "MavFrame": "mission_planner.mission.model",
    "build_mission": "mission_planner.mission.builder",
    "build_mission_from": "mission_planner.mission.builder",
    "write_plan_outputs": "mission_planner.mission.builder",
    "PlanDocument": "mission_planner.mission.plan_file",
    "read_plan_json": "mission_planner.mission.plan_file",
    "parse_plan_json": "mission_planner.mission.plan_file",
    "write_plan_json": "mission_planner.mission.plan_file",
    "ValidationDocument": "mission_planner.mission.documents",
    "read_validation_json": "mission_planner.mission.documents",
    "BatchDocument": "mission_planner.mission.documents",
    "read_mission": "mission_planner.mission.formats",
    "write_mission": "mission_planner.mission.formats",
    "MissionFormat": "mission_planner.mission.formats",
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from mission_planner.mission.builder import (
        build_mission,
        build_mission_from,
        write_plan_outputs,
    )
    from mission_planner.mission.documents import (
        BatchDocument,
        ValidationDocument,
        read_validation_json,
    )
    from mission_planner.mission.formats import (
        MissionFormat,
        read_mission,
        write_mission,
    )
    from mission_planner.mission.model import (
        FenceCircle,
        HomePosition,
        MavCmd,
        MavFrame,
        Mission,
        MissionItem,
    )
    from mission_planner.mission.plan_file import (
        PlanDocument,
        parse_plan_json,
        read_plan_json,
        write_plan_json,
    )
