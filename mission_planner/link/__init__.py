"""The link: MAVLink sessions with a vehicle (one pymavlink adapter, `mavlink.py`) and the
mission protocol over them (upload, download, verify, clear)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mission_planner.lazy import lazy_exports

_NAMES: dict[str, str] = {
    "Session": "mission_planner.link.session",
    "Upload": "mission_planner.link.session",
    "upload": "mission_planner.link.session",
    "download": "mission_planner.link.session",
    "clear": "mission_planner.link.session",
    "connected": "mission_planner.link.session",
    "MavlinkLink": "mission_planner.link.mavlink",
    "Link": "mission_planner.link.mavlink",
    "parse_url": "mission_planner.link.mavlink",
    "DEFAULT_GCS_URL": "mission_planner.link.mavlink",
    "Timing": "mission_planner.link.transfer",
    "UploadReport": "mission_planner.link.transfer",
    "upload_mission": "mission_planner.link.transfer",
    "download_mission": "mission_planner.link.transfer",
    "held_mission": "mission_planner.link.transfer",
    "TransferError": "mission_planner.link.errors",
    "TransferTimeout": "mission_planner.link.errors",
    "MissionRefused": "mission_planner.link.errors",
    "VerifyMismatch": "mission_planner.link.errors",
    "FenceRefused": "mission_planner.link.errors",
    "MalformedFence": "mission_planner.link.errors",
    "Result": "mission_planner.link.errors",
    "Clock": "mission_planner.link.clock",
    "SimulatedClock": "mission_planner.link.clock",
    "read_param": "mission_planner.link.params",
    "read_all": "mission_planner.link.params",
    "set_param": "mission_planner.link.params",
    "set_params": "mission_planner.link.params",
    "check_params": "mission_planner.link.params",
    "ParamCheck": "mission_planner.link.params",
    "NoParamProtocol": "mission_planner.link.errors",
    "ParamCheckFailed": "mission_planner.link.errors",
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from mission_planner.link.clock import Clock, SimulatedClock
    from mission_planner.link.errors import (
        FenceRefused,
        MalformedFence,
        MissionRefused,
        NoParamProtocol,
        ParamCheckFailed,
        Result,
        TransferError,
        TransferTimeout,
        VerifyMismatch,
    )
    from mission_planner.link.mavlink import DEFAULT_GCS_URL, Link, MavlinkLink, parse_url
    from mission_planner.link.params import (
        ParamCheck,
        check_params,
        read_all,
        read_param,
        set_param,
        set_params,
    )
    from mission_planner.link.session import Session, Upload, clear, connected, download, upload
    from mission_planner.link.transfer import (
        Timing,
        UploadReport,
        download_mission,
        held_mission,
        upload_mission,
    )
