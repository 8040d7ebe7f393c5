"""Our files in readers nobody here wrote: pymavlink's MAVWPLoader and MAVSDK's importers.

The MAVSDK importers run inside MAVSDK's C++ core and need a connected system, so the
fixture starts a MAVSDK instance configured as an autopilot on a free UDP port of
127.0.0.1 and a ground-side MAVSDK connected to it.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from mission_planner.firmware import Firmware
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import read_mission, write_mission
from mission_planner.mission.model import Mission, MissionItem
from mission_planner.world.scenario_file import parse_scenario

PAPER = Path(__file__).parents[1] / "missions" / "paper.yaml"
WAYPOINTS_M = [
    [0.0, 0.0, 1500.0],
    [800.0, 1200.0, 1380.0],
    [1900.0, 2600.0, 1440.0],
    [2900.0, 4100.0, 1500.0],
    [3250.0, 5000.0, 1500.0],
]
MISSIONS: dict[str, dict[str, Any]] = {
    "loiter": {},
    # (the terrain frame needs a DEM now: tests/test_export_gis.py exports it over one)
    "land": {"end": {"behaviour": "land"}, "altitude_frame": "amsl"},
    "rtl": {"end": {"behaviour": "rtl"}, "takeoff": {"enabled": False}, "altitude_frame": "amsl"},
}


def _mission(kind: str, firmware: Firmware) -> Mission:
    spec = yaml.safe_load(PAPER.read_text())
    spec["mission"] = MISSIONS[kind]
    return build_mission_from(parse_scenario(spec), WAYPOINTS_M, firmware=firmware)


def _float32_close(ours: float, theirs: float) -> bool:
    if math.isnan(ours):
        return math.isnan(theirs)
    return bool(np.float32(ours) == np.float32(theirs))


def _matches(ours: MissionItem, theirs: Any, *, int_coordinates: bool) -> bool:
    """One of our items against a reader's MISSION_ITEM(_INT)-like object."""
    if int_coordinates:
        # One unit of 1e-7 degree: a .waypoints file carries 8 decimals, and MAVSDK's
        # importer may truncate them to MISSION_ITEM_INT's integers rather than round.
        lat_ok = abs(theirs.x - ours.latitude_deg * 1e7) <= 1.0 + 1e-6
        lon_ok = abs(theirs.y - ours.longitude_deg * 1e7) <= 1.0 + 1e-6
    else:
        lat_ok = abs(theirs.x - ours.latitude_deg) <= 1e-7
        lon_ok = abs(theirs.y - ours.longitude_deg) <= 1e-7
    return (
        theirs.seq == ours.seq
        and theirs.frame == ours.frame
        and theirs.command == ours.command
        and bool(theirs.autocontinue) == ours.autocontinue
        and all(
            _float32_close(p, getattr(theirs, f"param{i}"))
            for i, p in enumerate(ours.params, start=1)
        )
        and lat_ok
        and lon_ok
        and abs(theirs.z - ours.altitude_m) <= 0.01
    )


# ----------------------------------------------------------------- pymavlink


@pytest.mark.parametrize("firmware", list(Firmware))
@pytest.mark.parametrize("kind", sorted(MISSIONS))
@pytest.mark.slow
def test_waypoints_load_in_pymavlink_mavwploader(
    kind: str, firmware: Firmware, tmp_path: Path
) -> None:
    from pymavlink import mavutil, mavwp

    # MAVWPLoader builds its items for the wire protocol MAVLINK20 names now, with the
    # class of the dialect mavutil loaded then: a module of this worker's that set the
    # variable after another had loaded MAVLink 1 leaves them apart (a TypeError on
    # MISSION_ITEM's arguments). Load the dialect again for the protocol named.
    if mavutil.mavlink20() != (getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "") == "2.0"):
        mavutil.set_dialect(mavutil.current_dialect)
    mission = _mission(kind, firmware)
    path = write_mission(mission, tmp_path / "m.waypoints")
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(mission.with_firmware(Firmware.ARDUPILOT).items)
    theirs = [loader.wp(i) for i in range(loader.count())]
    ours = mission.with_firmware(Firmware.ARDUPILOT).items  # a .waypoints has home at row 0
    for a, b in zip(ours, theirs, strict=True):
        assert _matches(a, b, int_coordinates=False), (a, b)
        assert bool(b.current) == a.current
    # And back: the file MAVProxy writes from it reads as the same mission (its '%f'
    # keeps 6 decimals, so positions agree to 1e-6 degrees there).
    saved = tmp_path / "mavproxy.waypoints"
    loader.save(str(saved))
    back = read_mission(saved, firmware=firmware)
    for a, b in zip(mission.items, back.items, strict=True):
        assert a.same_as(b, deg_tol=1e-6), (a, b)


# ----------------------------------------------------------------- MAVSDK


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def mavsdk_mission_raw() -> Iterator[Any]:
    """MissionRaw of a ground-side MAVSDK connected to a MAVSDK 'autopilot' over UDP."""
    from mavsdk import mavsdk
    from mavsdk.component_type import ComponentType
    from mavsdk.connection_result import ConnectionResult
    from mavsdk.plugins.mission_raw.mission_raw import MissionRaw

    port = _free_udp_port()
    autopilot = mavsdk.Mavsdk(
        mavsdk.Configuration.create_with_component_type(ComponentType.AUTOPILOT)
    )
    ground = mavsdk.Mavsdk(
        mavsdk.Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    )
    try:
        assert autopilot.add_any_connection(f"udpin://127.0.0.1:{port}") == ConnectionResult.SUCCESS
        assert ground.add_any_connection(f"udpout://127.0.0.1:{port}") == ConnectionResult.SUCCESS
        system = ground.first_autopilot(20.0)
        assert system is not None, "the MAVSDK autopilot never appeared on the link"
        mission_raw = MissionRaw(system)
        yield mission_raw
        mission_raw.destroy()
    finally:
        ground.destroy()
        autopilot.destroy()


@pytest.mark.slow
@pytest.mark.parametrize("firmware", list(Firmware))
@pytest.mark.parametrize("kind", sorted(MISSIONS))
def test_plan_imports_in_mavsdk_with_the_same_items(
    mavsdk_mission_raw: Any, kind: str, firmware: Firmware, tmp_path: Path
) -> None:
    mission = _mission(kind, firmware)
    path = write_mission(mission, tmp_path / "m.plan")
    imported = mavsdk_mission_raw.import_qgroundcontrol_mission(str(path))
    # Our MAVSDK autopilot reports a generic autopilot, so MAVSDK adds no home item: it
    # gets the items after home, numbered from 0, as QGroundControl would upload to PX4.
    ours = mission.with_firmware(Firmware.PX4).items
    theirs = imported.mission_items
    assert len(theirs) == len(ours)
    for a, b in zip(ours, theirs, strict=True):
        assert _matches(a, b, int_coordinates=True), (a, b)
    fences = imported.geofence_items
    assert len(fences) == len(mission.fence_circles) == 6
    for fence, item in zip(mission.fence_circles, fences, strict=True):
        assert item.command == 5004  # MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        assert item.param1 == pytest.approx(fence.radius_m)
        assert abs(item.x - fence.latitude_deg * 1e7) <= 0.5 + 1e-6
        assert abs(item.y - fence.longitude_deg * 1e7) <= 0.5 + 1e-6
    assert imported.rally_items == []


@pytest.mark.slow
@pytest.mark.parametrize("firmware", list(Firmware))
@pytest.mark.parametrize("kind", sorted(MISSIONS))
def test_waypoints_import_in_mavsdk_with_the_same_items(
    mavsdk_mission_raw: Any, kind: str, firmware: Firmware, tmp_path: Path
) -> None:
    mission = _mission(kind, firmware)
    path = write_mission(mission, tmp_path / "m.waypoints")
    imported = mavsdk_mission_raw.import_mission_planner_mission(str(path))
    ours = mission.with_firmware(Firmware.ARDUPILOT).items  # home is row 0 of the file
    theirs = imported.mission_items
    assert len(theirs) == len(ours)
    for a, b in zip(ours, theirs, strict=True):
        assert _matches(a, b, int_coordinates=True), (a, b)


@pytest.mark.slow
def test_mavsdk_reads_the_fixtures_as_we_do(mavsdk_mission_raw: Any) -> None:
    data = Path(__file__).parent / "data"
    plan = read_mission(data / "mavsdk-qgc-sample.plan")
    imported = mavsdk_mission_raw.import_qgroundcontrol_mission(
        str(data / "mavsdk-qgc-sample.plan")
    )
    assert all(
        _matches(a, b, int_coordinates=True)
        for a, b in zip(plan.items, imported.mission_items, strict=True)
    )
    waypoints = read_mission(data / "mission-planner.waypoints")
    imported = mavsdk_mission_raw.import_mission_planner_mission(
        str(data / "mission-planner.waypoints")
    )
    assert len(imported.mission_items) == len(waypoints.items)
    assert all(
        _matches(a, b, int_coordinates=True)
        for a, b in zip(waypoints.items, imported.mission_items, strict=True)
    )
