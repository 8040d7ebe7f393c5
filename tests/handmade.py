"""A hand-made paper mission for the flight and SITL tests (not the planner's: fixed points).

A zig-zag west of the paper scenario's threats, clear of each by at least the 100 m margin
plus 37 m once filleted at R_min, climbing and diving within 3 degrees; written as an
ArduPilot mission (home, take-off, speed, waypoints relative to home) like the exporter's.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mission_planner.firmware import Firmware
from mission_planner.mission.model import HomePosition, Mission, MissionItem, home_item
from mission_planner.world.scenario import Scenario

# Map units of the paper scenario (x 50 m): start, five waypoints, goal.
PAPER_ZIGZAG_UNITS = (
    (0, 0, 30),
    (3, 26, 29),
    (2, 50, 28),
    (14, 74, 27.6),
    (32, 84, 28.2),
    (46, 93, 29),
    (65, 100, 30),
)


def paper_zigzag_m(scenario: Scenario) -> NDArray[np.float64]:
    return np.asarray(PAPER_ZIGZAG_UNITS, dtype=float) * scenario.scale


def ardupilot_mission(points_m: NDArray[np.float64], scenario: Scenario) -> Mission:
    """home, NAV_TAKEOFF, DO_CHANGE_SPEED, then every point as a NAV_WAYPOINT (frame 3)."""
    frame = scenario.frame.geo
    home = HomePosition(
        latitude_deg=frame.latitude_deg,
        longitude_deg=frame.longitude_deg,
        altitude_m=frame.altitude_m,
    )
    geo = frame.to_geodetic(points_m)
    items = [
        home_item(home),
        MissionItem(
            seq=1,
            frame=3,
            command=22,
            param1=10.0,
            altitude_m=float(points_m[0, 2]) - home.altitude_m,
        ),
        MissionItem(
            seq=2,
            frame=2,
            command=178,
            param1=0.0,
            param2=scenario.vehicle.cruise_speed_m_s,
            param3=-1.0,
        ),
    ]
    for lat, lon, alt in geo:
        items.append(
            MissionItem(
                seq=len(items),
                frame=3,
                command=16,
                latitude_deg=float(lat),
                longitude_deg=float(lon),
                altitude_m=float(alt) - home.altitude_m,
            )
        )
    return Mission(items=tuple(items), planned_home=home, firmware=Firmware.ARDUPILOT)
