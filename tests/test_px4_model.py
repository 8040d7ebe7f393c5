"""The PX4 fixed-wing mission model: its laws against hand-computed values, and a PX4
export of the paper mission flown in JSBSim as PX4 flies it, where it differs from the
ArduPlane flight of the same mission."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from pydantic import ValidationError

from flightsim.auto import flight_guidance
from flightsim.autopilot import PHASES, AutopilotParams, loiter_radius
from flightsim.px4 import (
    Npfg,
    Px4HeightDemand,
    Px4Mode,
    Px4Params,
    acceptance_radius,
    adapted_period,
    first_order_hold_altitude,
    switch_distance,
    track_error_bound,
)
from flightsim.settings import SimulationSpec
from flightsim.validate import validate
from mission_planner.firmware import Firmware
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.model import MavCmd
from mission_planner.path.flyable import PX4_ARC_STEP_DEG, fillet_arc_waypoints_m
from mission_planner.world.scenario_file import load_scenario

from handmade import paper_zigzag_m

GAIN = 4 * math.pi * 0.7 / 10  # NPFG's p gain at the default period and damping


@pytest.fixture
def defaults() -> Px4Params:
    return Px4Params.of({})


def test_the_defaults_are_px4_v1_15s(defaults):
    p = defaults
    assert (p.acceptance_radius_m, p.altitude_acceptance_m, p.loiter_radius_m) == (10, 10, 80)
    assert (p.npfg_period_s, p.npfg_damping, p.npfg_switch_distance_multiplier) == (10, 0.7, 0.32)
    assert (p.roll_limit_deg, p.tecs_time_const_s, p.height_rate_ff) == (50, 5, 0.3)
    assert (p.climb_rate_target_m_s, p.sink_rate_target_m_s) == (3, 2)
    assert (p.tecs_climb_max_m_s, p.tecs_sink_max_m_s, p.takeoff_pitch_min_deg) == (5, 5, 10)
    assert (p.rtl_return_alt_m, p.rtl_descend_alt_m) == (60, 30)
    # mission.param's PX4 names are read.
    over = Px4Params.of({"FW_R_LIM": 45, "FW_AIRSPD_MIN": 41, "RTL_RETURN_ALT": 1003})
    assert (over.roll_limit_deg, over.takeoff_airspeed_m_s, over.rtl_return_alt_m) == (45, 41, 1003)


@pytest.mark.parametrize(
    ("ground_speed", "expected_switch", "expected_accept"),
    [
        (45.0, 0.32 * 45 * 10 * 0.7, 0.32 * 45 * 10 * 0.7),  # 100.8 m: the switch distance
        (2.0, 0.32 * 2 * 7, 10.0),  # 4.5 m: NAV_ACC_RAD is larger
        (0.5, 0.32 * 0.5 * 7 * (0.25 + 1), 10.0),  # the bound's floor below 1 m/s
    ],
)
def test_the_acceptance_is_navigators_for_fixed_wing(
    defaults, ground_speed, expected_switch, expected_accept
):
    switch = switch_distance(defaults, ground_speed)
    assert switch == pytest.approx(expected_switch)
    assert acceptance_radius(defaults, switch) == pytest.approx(expected_accept)


def test_the_switch_distance_is_capped_at_500_m():
    slow = Px4Params.of({"NPFG_PERIOD": 100.0})
    assert switch_distance(slow, 45.0) == 500.0


def test_the_period_is_bounded_by_the_roll_response_and_the_curvature(defaults):
    lower = 4 * math.pi * 0.5 * 0.7 * 1.5  # 6.6 s
    assert adapted_period(defaults) == 10.0
    assert adapted_period(Px4Params.of({"NPFG_PERIOD": 3.0})) == pytest.approx(lower)
    # A tight circle (1 rad/s of turn): critically damped at 4 pi 0.7 / 1 = 8.8 s.
    assert adapted_period(defaults, 1.0) == pytest.approx(4 * math.pi * 0.7)
    assert adapted_period(defaults, 0.1) == 10.0  # 88 s: no bound


def test_npfg_on_the_line_demands_nothing_and_steers_back_from_either_side(defaults):
    line = ((0.0, 0.0), (5000.0, 0.0))  # due north, north-east axes
    on_line = Npfg(defaults).waypoints(*line, (100.0, 0.0), (45.0, 0.0), (0.0, 0.0))
    assert on_line == pytest.approx(0.0, abs=1e-9)
    east = Npfg(defaults).waypoints(*line, (100.0, 50.0), (45.0, 0.0), (0.0, 0.0))
    west = Npfg(defaults).waypoints(*line, (100.0, -50.0), (45.0, 0.0), (0.0, 0.0))
    assert east == pytest.approx(-west) and east < 0
    # By hand: bound 45 x 7 = 315 m, look-ahead pi/2 (1 - 50/315)^2 from the normal; the
    # bearing is that far from straight at the line, the demand p V sin(bearing error).
    look = 0.5 * math.pi * (1 - 50 / 315) ** 2
    assert east == pytest.approx(GAIN * 45 * math.sin(-(0.5 * math.pi - look)), rel=1e-9)
    # Far off the line it flies straight at it: a 90 degree error, p V.
    far = Npfg(defaults).waypoints(*line, (100.0, 2000.0), (45.0, 0.0), (0.0, 0.0))
    assert far == pytest.approx(-GAIN * 45)


def test_npfg_holds_the_largest_demand_beyond_90_degrees(defaults):
    back = Npfg(defaults).waypoints((0.0, 0.0), (5000.0, 0.0), (100.0, 1.0), (-45.0, 1.0), (0, 0))
    assert abs(back) == pytest.approx(GAIN * math.hypot(45.0, 1.0))


def test_npfg_wind_is_crabbed_into(defaults):
    # On the line with a 10 m/s wind from the west, the heading crabbed into it so the
    # track is along the line: no demand.
    wind = (0.0, 10.0)
    air = (math.sqrt(45**2 - 10**2), -10.0)
    vel = (air[0] + wind[0], air[1] + wind[1])
    demand = Npfg(defaults).waypoints((0.0, 0.0), (5000.0, 0.0), (100.0, 0.0), vel, wind)
    assert demand == pytest.approx(0.0, abs=1e-9)


def test_npfg_on_the_circle_demands_the_centripetal_acceleration(defaults):
    npfg = Npfg(defaults)
    # On a 429 m circle round the origin, at its north point, flying east: clockwise.
    demand = npfg.loiter((0.0, 0.0), 429.0, True, (429.0, 0.0), (0.0, 45.0), (0.0, 0.0))
    assert demand == pytest.approx(45.0**2 / 429.0, rel=1e-9)
    assert npfg.on_circle
    ccw = Npfg(defaults).loiter((0.0, 0.0), 429.0, False, (429.0, 0.0), (0.0, -45.0), (0, 0))
    assert ccw == pytest.approx(-(45.0**2) / 429.0, rel=1e-9)


def test_the_altitude_setpoint_is_sloped_to_reach_the_waypoint_at_the_acceptance():
    # A 1000 m leg from 1400 to 1410 m, reached 100 m before the waypoint.
    assert first_order_hold_altitude(1400, 1410, 1000, 1000, 100) == 1400
    assert first_order_hold_altitude(1400, 1410, 1000, 550, 100) == pytest.approx(1405)
    assert first_order_hold_altitude(1400, 1410, 1000, 100, 100) == 1410
    assert first_order_hold_altitude(1400, 1410, 80, 60, 100) == 1410  # too short to slope


def test_tecs_reference_climbs_at_the_target_rate_and_feeds_part_of_it_forward(defaults):
    shaping = Px4HeightDemand(defaults)
    shaping.reset(1000.0)
    dt = 0.1
    for _ in range(100):  # 10 s of a 100 m step: 3 m/s, reached at 7 m/s^2
        altitude, feed = shaping.update(1100.0, dt)
    assert altitude == pytest.approx(1000 + 3 * 10 - 3**2 / (2 * 7), abs=0.3)
    assert feed == pytest.approx(0.3 * 3)
    for _ in range(400):
        altitude, feed = shaping.update(1100.0, dt)
    assert altitude == pytest.approx(1100.0) and feed == 0.0  # no overshoot
    shaping.reset(1000.0)
    for _ in range(100):
        altitude, _ = shaping.update(900.0, dt)
    assert shaping.rate_m_s == pytest.approx(-2.0)  # FW_T_SINK_R_SP


def test_the_loiter_radius_is_the_items_or_nav_loiter_rad_unscaled(defaults):
    mode = Px4Mode(
        commands=(), params=defaults, home_m=(0, 0, 0), runway_heading_rad=0, cruise_eas_m_s=40
    )
    from flightsim.autopilot import NavCommand

    item = NavCommand(kind="loiter", seq=3, x_m=0, y_m=0, z_m=1500, radius_m=400.0)
    assert mode._loiter_radius(item, 1.1) == 400.0
    assert mode._loiter_radius(replace(item, radius_m=0.0), 1.1) == 80.0
    # ArduPlane (no NAVL1_LIM_BANK) scales the same item by (TAS/EAS)^2.
    assert loiter_radius(AutopilotParams.of({}), 400.0, 1.1, 40.0) == pytest.approx(484.0)


def test_the_guidance_follows_the_missions_firmware(tmp_path):
    paper = load_scenario("missions/paper.yaml")
    points = paper_zigzag_m(paper)
    px4 = build_mission_from(paper, points, firmware="px4")
    ardupilot = build_mission_from(paper, points, firmware="ardupilot")
    assert SimulationSpec().guidance == "auto"
    assert flight_guidance(px4, SimulationSpec()) == "px4"
    assert flight_guidance(ardupilot, SimulationSpec()) == "arduplane"
    assert flight_guidance(px4, SimulationSpec(guidance="arduplane")) == "arduplane"
    assert flight_guidance(ardupilot, SimulationSpec(guidance="px4")) == "px4"
    with pytest.raises(ValidationError):
        SimulationSpec(guidance="inav")


@pytest.fixture(scope="module")
def paper():
    return load_scenario("missions/paper.yaml")


@pytest.fixture(scope="module")
def exports(paper):
    points = paper_zigzag_m(paper)
    out = {fw: build_mission_from(paper, points, firmware=fw) for fw in ("px4", "ardupilot")}
    # ArduPilot's items (one waypoint per corner, the fillet's acceptance radius in param2)
    # numbered for PX4: what PX4 would fly without the arc waypoints of its own export.
    ardu = out["ardupilot"]
    items = tuple(replace(i, seq=k, current=k == 0) for k, i in enumerate(ardu.items[1:]))
    out["px4_corners"] = replace(ardu, items=items, firmware=Firmware.PX4)
    return out


@pytest.mark.slow
def test_a_px4_export_flies_each_fillet_as_waypoints_on_its_arc(paper, exports):
    """PX4 reads no acceptance radius for a fixed-wing waypoint: its export replaces each
    corner by points on the fillet, at most PX4_ARC_STEP_DEG of turn apart, on the arc
    and at the heights of the smoothed path the checks passed."""
    from flightsim.score import nearest_with_height
    from mission_planner.path.fillet import corners
    from mission_planner.path.flyable import smooth_path

    points = paper_zigzag_m(paper)
    smoothed = smooth_path(points, paper)
    arc = fillet_arc_waypoints_m(smoothed)
    off, z_path, _ = nearest_with_height(smoothed.points_enu_m, arc)
    assert off.max() < 0.05 and np.abs(arc[:, 2] - z_path).max() < 0.01
    c = corners(points, paper.vehicle.turn_radius_min_m)
    turns = np.degrees(np.abs(c.turn_rad[1:-1]))
    expected = 2 + sum(math.ceil(t / PX4_ARC_STEP_DEG - 1e-9) + 1 for t in turns)
    assert len(arc) == expected
    waypoints = [i for i in exports["px4"].items if i.command == MavCmd.NAV_WAYPOINT]
    assert len(waypoints) == len(arc) and all(i.param2 == 0.0 for i in waypoints)
    heading = np.unwrap(np.arctan2(*np.diff(arc[:, :2], axis=0).T[::-1]))
    assert np.degrees(np.abs(np.diff(heading))).max() <= PX4_ARC_STEP_DEG + 1e-6
    for i in range(1, len(points) - 1):  # every interior arc point at the arc's radius
        d = np.hypot(*(arc[:, :2] - c.centre_m[i]).T)
        assert np.sum(np.abs(d - c.radius_m[i]) < 1e-6) >= 2


@pytest.mark.slow
def test_the_arc_waypoints_keep_px4_on_the_checked_path(paper, exports):
    arcs = validate(exports["px4"], paper, SimulationSpec(aircraft="c172p"))
    corners_only = validate(exports["px4_corners"], paper, SimulationSpec(aircraft="c172p"))
    assert arcs.report.guidance == corners_only.report.guidance == "px4"
    assert arcs.report.cross_track.p95 < 0.7 * corners_only.report.cross_track.p95
    assert arcs.report.cross_track.max < corners_only.report.cross_track.max


@pytest.mark.slow
def test_a_px4_export_is_flown_as_px4_switching_at_the_npfg_distance(paper, exports):
    px4 = validate(exports["px4_corners"], paper, SimulationSpec(aircraft="c172p"))
    ardu = validate(exports["ardupilot"], paper, SimulationSpec(aircraft="c172p"))
    assert px4.log.guidance == px4.report.guidance == "px4"
    assert ardu.report.guidance == "arduplane"
    assert [p.name for p in px4.report.phases] == list(PHASES)
    assert px4.log.completed and px4.report.ending is not None
    # The item's acceptance radius (param2: 56 to 156 m here) is ArduPlane's; PX4 switches
    # at NPFG's switch distance, about 0.32 x 45 m/s x 7 s = 101 m, whatever param2 says.
    accept = {
        i.seq: i.param2 for i in exports["px4_corners"].items if i.command == MavCmd.NAV_WAYPOINT
    }
    points = px4.log.route.points_m
    distances = {
        accept[e.seqs[0]]: float(np.hypot(*(np.asarray(e.position_m)[:2] - points[e.index, :2])))
        for e in px4.log.events[1:-1]
    }
    switched = [d for radius, d in distances.items() if 85.0 <= d <= 106.0]
    assert len(switched) >= 3, distances
    assert 85.0 <= distances[56.0] <= 106.0 and 85.0 <= distances[156.0] <= 106.0
    # The loiter: the item's 429 m commanded as it is; ArduPlane flies it as it scales it.
    assert px4.report.ending.radius_commanded_m == 429.0
    assert px4.report.ending.radius_flown_m != pytest.approx(ardu.report.ending.radius_flown_m)


@pytest.mark.slow
def test_a_px4_mission_ending_at_its_last_waypoint_loiters_there(paper, exports):
    # ArduPlane turns the end of a mission into an RTL home; PX4 loiters where it finished
    # ("Mission finished, loitering") at NAV_LOITER_RAD: PX4's 80 m by default, which the
    # 45 degree roll limit cannot hold at 45 m/s; mission.param raises it to the vehicle's
    # turn radius (358 m at its 30 degrees of bank).
    mission = exports["px4_corners"]
    items = tuple(i for i in mission.items if i.command != MavCmd.NAV_LOITER_UNLIM)
    result = validate(replace(mission, items=items), paper, SimulationSpec(aircraft="c172p"))
    ending = result.report.ending
    assert ending is not None and ending.kind == "loiter"
    assert ending.radius_commanded_m == math.ceil(paper.vehicle.turn_radius_min_m) == 358.0
    assert ending.center_m is not None
    goal = result.log.route.points_m[-1]
    assert math.hypot(ending.center_m[0] - goal[0], ending.center_m[1] - goal[1]) < 110.0
    r_min = 45.0**2 / (9.80665 * math.tan(math.radians(45.0)))
    assert ending.radius_flown_m is not None and ending.radius_flown_m > 0.9 * r_min
    assert track_error_bound(45.0, 7.0) == pytest.approx(315.0)


@pytest.mark.slow
def test_px4_climbs_towards_its_takeoff_item_which_the_export_puts_at_the_climbs_end(
    paper, exports
):
    """PX4 climbs along the line from where it starts rolling towards the take-off item
    (at home the bearing would be the rounding's: PX4 SITL flew the paper climb on 172 deg
    for the runway's 245): a PX4 export puts it where the planned climb reaches the
    take-off altitude, ArduPlane's stays over home (it reads the altitude only)."""
    from flightsim.auto import AutoFlight
    from mission_planner.path.climb import plan_takeoff

    points = paper_zigzag_m(paper)
    climb_out = plan_takeoff(paper, points)  # the take-off the export flies
    assert climb_out is not None
    geo = paper.frame.geo
    takeoffs = {
        fw: next(i for i in exports[fw].items if i.command == MavCmd.NAV_TAKEOFF)
        for fw in ("px4", "ardupilot")
    }
    at = {fw: geo.to_local([t.latitude_deg, t.longitude_deg, 0.0]) for fw, t in takeoffs.items()}
    assert np.hypot(*np.asarray(at["ardupilot"])[:2]) < 0.01
    end = np.asarray(climb_out.takeoff_end_m[:2])
    assert np.hypot(*(np.asarray(at["px4"])[:2] - end)) < 0.1
    assert takeoffs["px4"].altitude_m == takeoffs["ardupilot"].altitude_m
    # Lined up 30 degrees off the line to the item, PX4 still climbs along that line.
    skew = (climb_out.heading_deg + 30.0) % 360.0
    flight = AutoFlight(
        exports["px4"], paper, SimulationSpec(aircraft="c172p"), runway_heading_deg=skew
    )
    while (
        not flight.done
        and flight.auto.current is not None
        and (
            flight.auto.current.kind == "takeoff"  # until NAV_TAKEOFF completes
        )
    ):
        flight.step()
    # Where NAV_TAKEOFF completes (the spiral's short climb, 0.7 km), the aircraft is
    # converging on the line to the item: off it by less than a quarter of what a climb
    # held on the heading it was lined up on would be (32 m against 370 m).
    xy = flight.log().position_m[:, :2]
    u = np.array([math.sin(math.radians(climb_out.heading_deg)),
                  math.cos(math.radians(climb_out.heading_deg))])  # fmt: skip
    off = abs(float(xy[-1, 0] * u[1] - xy[-1, 1] * u[0]))
    print(f"off the line at completion {off:.1f} m after {np.hypot(*xy[-1]):.0f} m")
    assert off < 0.25 * math.sin(math.radians(30.0)) * float(np.hypot(*xy[-1]))
