"""The land ending's descent in a loiter near the approach: where the straight descent from
the goal is too long, too steep or not clear, NAV_LOITER_TO_ALT placed clear of the threats,
the zones and the terrain, left on the tangent into the approach waypoint along the final
course; checked as flown, refused when nothing fits, exported for ArduPlane and PX4 and
flown by both firmware models as planned."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mission_planner.firmware import Firmware, profile_of
from mission_planner.firmware.storage import MISSION
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.model import MavCmd
from mission_planner.path.climb import EXIT_MARGIN_CAP_DEG, LEAD_IN_RADII
from mission_planner.path.descent import check_descent, plan_descent, straight_descent_problem
from mission_planner.path.ending import land_approach
from mission_planner.path.stage import check
from mission_planner.path.takeoff import SpiralClimb
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import load_scenario, parse_scenario

from helpers import MISSIONS

# Two waypoints ending 3.6 km north-west of home, 502.5 m above it: the straight descent
# to the approach (1500 m from home, 80 m above it) is 2.1 km long, at 11 deg.
WAYPOINTS_M = np.array([[-1500.0, 1500.0, 1000.0], [-1000.0, 3500.0, 1000.0]])


# The same with a first leg that descends 160 m over 2 km into them: PX4 flies it at
# V dh / (d - NAV_LOITER_RAD), so mission.param raises FW_T_SINK_R_SP to 4.5 m/s.
DESCENDING_M = np.vstack([[-1500.0, -500.0, 1160.0], WAYPOINTS_M])


def _scenario(firmware: str = "px4", max_dive_deg: float = 6.0, **end: Any) -> Scenario:
    data = load_scenario(MISSIONS / "paper.yaml").model_dump(mode="json")
    data["mission"]["end"] = {"behaviour": "land", **end}
    data["mission"]["firmware"] = firmware
    data["mission"]["takeoff"] = {"enabled": False}
    data["vehicle"]["max_dive_deg"] = max_dive_deg
    return parse_scenario(data, source="t.yaml")


def _with_threat(scenario: Scenario, x: float, y: float, radius: float) -> Scenario:
    data = scenario.model_dump(mode="json")
    s = scenario.scale
    threat = {"center": [x / s, y / s], "radius": radius / s, "level": 5}
    data["threats"] = [*data["threats"], threat]
    return parse_scenario(data, source="t.yaml")


def _descent(scenario: Scenario) -> SpiralClimb:
    sp = plan_descent(WAYPOINTS_M, scenario)
    assert sp is not None
    return sp


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_a_steep_straight_descent_is_replaced_by_a_spiral_into_the_final(firmware: str) -> None:
    scenario = _scenario(firmware)
    assert straight_descent_problem(WAYPOINTS_M, scenario) == "fails land_dive_angle"
    sp = _descent(scenario)
    approach = np.array(land_approach(WAYPOINTS_M, scenario).approach_m)
    assert sp.entry_altitude_m == WAYPOINTS_M[-1, 2] and sp.altitude_m == approach[2]
    profile = profile_of(Firmware(firmware))
    values = {**profile.param_defaults, **profile.loiter_sink_values(45.0, 6.0)}
    assert -sp.climb_rate_m_s == profile.loiter_sink_rate_m_s(values)
    assert -sp.climb_rate_m_s == (4.7 if firmware == "ardupilot" else 2.0)  # 45 sin 6 = 4.70
    # The exit line runs into the approach waypoint along the final course (towards home),
    # tangent to the flown circle, at least LEAD_IN_RADII flown radii before it.
    exit_m, centre = np.array(sp.exit_m), np.array(sp.center_m)
    line = approach[:2] - exit_m
    course = -approach[:2] / np.hypot(*approach[:2])
    assert line / np.hypot(*line) == pytest.approx(course, abs=1e-6)
    assert np.hypot(*line) >= LEAD_IN_RADII * sp.flown_radius_m - 1e-6
    assert np.hypot(*(exit_m - centre)) == pytest.approx(sp.flown_radius_m)
    assert abs(float((exit_m - centre) @ course)) < 1e-6  # tangent: radius normal to the line
    report = check(WAYPOINTS_M, scenario)
    quantities = {e.quantity for e in report.entries if e.kind == "ending"}
    assert "land_dive_angle" not in quantities and "land_agl_min" not in quantities
    spiral = [e for e in report.entries if e.quantity.startswith("land_spiral")]
    assert spiral and all(e.passed for e in spiral)


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
@pytest.mark.parametrize("drop_m", [0.0, 80.0, 160.0])
def test_the_descent_sinks_at_what_mission_param_sets_for_the_legs(
    firmware: str, drop_m: float
) -> None:
    """PX4's loiter descends at FW_T_SINK_R_SP, which mission.param raises for the legs'
    descents (as flown: points on the fillets' arcs): the spiral is planned at that rate,
    not at the default. ArduPlane's is TECS_SINK_MAX, whatever the legs."""
    scenario = _scenario(firmware)
    waypoints = np.vstack([[-1500.0, -500.0, 1000.0 + drop_m], WAYPOINTS_M])
    sp = _descent_of(waypoints, scenario)
    from mission_planner.mission.params import mission_needs

    mission = build_mission_from(scenario, waypoints)
    needs = {n.names[0]: n.value for n in mission_needs(mission, scenario)}
    name = "TECS_SINK_MAX" if firmware == "ardupilot" else "FW_T_SINK_R_SP"
    assert -sp.climb_rate_m_s == needs[name]
    if firmware == "px4":
        assert needs[name] == {0.0: 2.0, 80.0: 2.3, 160.0: 4.5}[drop_m]
    else:
        assert needs[name] == 4.7


def test_a_px4_descent_steeper_than_the_dive_limit_is_refused() -> None:
    """A first leg PX4 must descend at 10.7 m/s (mission.param's FW_T_SINK_R_SP) makes its
    loiter sink at 13.7 deg at 45 m/s, steeper than the 6 deg limit: no spiral fits, and
    the check fails the straight descent."""
    scenario = _scenario("px4")
    waypoints = np.vstack([[-1500.0, -500.0, 1200.0], WAYPOINTS_M])
    assert plan_descent(waypoints, scenario) is None
    assert plan_descent(WAYPOINTS_M, scenario) is not None
    failed = {e.quantity for e in check(waypoints, scenario).entries if not e.passed}
    assert "land_dive_angle" in failed


def _descent_of(waypoints: np.ndarray, scenario: Scenario) -> SpiralClimb:
    sp = plan_descent(waypoints, scenario)
    assert sp is not None
    return sp


def test_a_straight_descent_within_the_limits_stays_straight() -> None:
    scenario = _scenario()
    low = WAYPOINTS_M.copy()
    low[:, 2] = 600.0  # 22.5 m above the approach over 2.1 km
    assert straight_descent_problem(low, scenario) is None
    assert plan_descent(low, scenario) is None
    assert "land_dive_angle" in {e.quantity for e in check(low, scenario).entries}


def test_a_straight_descent_longer_than_the_limit_spirals_and_the_limit_is_checked() -> None:
    low = WAYPOINTS_M.copy()
    low[:, 2] = 700.0  # 4 deg: not too steep
    scenario = _scenario(max_straight_descent_m=1000.0)
    assert "max_straight_descent_m" in (straight_descent_problem(low, scenario) or "")
    assert plan_descent(low, scenario) is not None
    loose = _scenario(max_straight_descent_m=5000.0)
    assert plan_descent(low, loose) is None
    (length,) = check_descent(None, low, loose).entries
    assert length.quantity == "land_straight_descent_length" and length.passed


def test_a_threat_on_the_planned_circle_moves_it_and_fails_the_old_one() -> None:
    scenario = _scenario()
    sp = _descent(scenario)
    opposite = 2 * np.array(sp.center_m) - np.array(sp.exit_m)  # on the circle, across it
    blocked = _with_threat(scenario, *opposite, 200.0)
    moved = _descent(blocked)
    assert moved.center_m != sp.center_m
    assert check_descent(moved, WAYPOINTS_M, blocked).passed
    failed = {e.quantity for e in check_descent(sp, WAYPOINTS_M, blocked).entries if not e.passed}
    assert failed == {"land_spiral_threat_clearance"}


@pytest.mark.slow
def test_nothing_fits_the_straight_descent_is_kept_and_fails() -> None:
    # PX4 sinks at FW_T_SINK_R_SP (2 m/s): 2.5 deg at 45 m/s, steeper than 2 deg.
    steep = _scenario(max_dive_deg=2.0)
    assert plan_descent(WAYPOINTS_M, steep) is None
    failed = {e.quantity for e in check(WAYPOINTS_M, steep).entries if not e.passed}
    assert "land_dive_angle" in failed
    # A threat on the approach waypoint: every exit line runs into it.
    approach = land_approach(WAYPOINTS_M, _scenario()).approach_m
    walled = _with_threat(_scenario(), approach[0], approach[1], 300.0)
    assert plan_descent(WAYPOINTS_M, walled) is None
    failed = {e.quantity for e in check(WAYPOINTS_M, walled).entries if not e.passed}
    assert "land_dive_angle" in failed


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_the_descent_is_exported_between_land_start_and_the_approach(firmware: str) -> None:
    scenario = _scenario(firmware)
    sp = _descent(scenario)
    mission = build_mission_from(scenario, WAYPOINTS_M)
    items = list(mission.mission_items)
    commands = [int(i.command) for i in items]
    assert commands[-4:] == [MavCmd.DO_LAND_START, MavCmd.NAV_LOITER_TO_ALT,
                             MavCmd.NAV_WAYPOINT, MavCmd.NAV_LAND]  # fmt: skip
    loiter = items[-3]
    home_z = scenario.frame.home.altitude_m
    assert loiter.altitude_m == pytest.approx(sp.altitude_m - home_z, abs=0.01)
    assert loiter.param2 == (sp.radius_m if sp.clockwise else -sp.radius_m)
    assert loiter.param4 == 1.0
    centre = scenario.frame.geo.to_local([loiter.latitude_deg, loiter.longitude_deg, 0.0])
    assert centre[:2] == pytest.approx(sp.center_m, abs=0.01)
    from mission_planner.mission.params import mission_needs

    needs = {n.names[0]: n.value for n in mission_needs(mission, scenario)}
    assert needs.get("TECS_SINK_MAX") == (4.7 if firmware == "ardupilot" else None)
    kept = profile_of(Firmware(firmware)).kept(
        int(loiter.command), int(loiter.frame), MISSION, fixed_wing=True
    )
    assert kept.params[1].stored(loiter.param2) == loiter.param2


@pytest.mark.slow
@pytest.mark.parametrize(
    ("firmware", "waypoints"),
    [("ardupilot", WAYPOINTS_M), ("px4", WAYPOINTS_M), ("px4", DESCENDING_M)],
    ids=["ardupilot", "px4", "px4-legs-raise-the-sink"],
)
def test_each_firmware_model_flies_the_descent_as_planned(
    firmware: str, waypoints: np.ndarray
) -> None:
    from flightsim.auto import AutoFlight, flight_setup

    scenario = _scenario(firmware)
    sp = _descent_of(waypoints, scenario)
    mission = build_mission_from(scenario, waypoints)
    setup = flight_setup(mission, scenario, scenario.simulation)
    flight = AutoFlight(
        mission, scenario, scenario.simulation, runway_heading_deg=setup.runway_heading_deg,
        course_error_deg=setup.course_error_deg, airframe=setup.airframe,
    )  # fmt: skip
    loiter = next(c for c in flight.plan.commands if c.kind == "loiter_to_alt")
    rows = []
    while not flight.done and not flight.auto.climb_exits:
        flight.step()
        if flight.auto.current is loiter:
            x, y, z = flight.position_m()
            rows.append((flight.time_s, math.hypot(x - loiter.x_m, y - loiter.y_m), z))
    assert flight.crash is None and flight.auto.climb_exits
    assert flight.auto.phase == "ending"
    r = np.array(rows)
    settled = r[r[:, 0] > r[0, 0] + 60.0]
    assert settled[:, 1].max() <= sp.flown_radius_m * 1.15  # the cylinder checked
    sinking = r[(r[:, 2] < sp.entry_altitude_m - 50) & (r[:, 2] > sp.altitude_m + 30)]
    rate = -np.polyfit(sinking[:, 0], sinking[:, 2], 1)[0]
    assert rate <= -sp.climb_rate_m_s * 1.05  # no faster than the profile checked
    x, y, z = flight.auto.climb_exits[0]
    centre = np.array(sp.center_m)
    a_flown = math.atan2(y - centre[1], x - centre[0])
    a_plan = math.atan2(sp.exit_m[1] - centre[1], sp.exit_m[0] - centre[0])
    early = math.degrees((a_flown - a_plan) * (1 if sp.clockwise else -1))
    early = (early + 180.0) % 360.0 - 180.0
    assert -5.0 <= early <= EXIT_MARGIN_CAP_DEG
    assert abs(z - sp.altitude_m) <= profile_of(Firmware(firmware)).loiter_alt_reached_m
    print(
        f"{firmware}: radius {settled[:, 1].mean():.0f} m (planned {sp.flown_radius_m:.0f}), "
        f"sink {rate:.2f} m/s (planned {-sp.climb_rate_m_s:.2f}), exit {early:.1f} deg early, "
        f"{r[-1, 0] - r[0, 0]:.0f} s in the loiter"
    )
