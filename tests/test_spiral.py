"""The take-off that climbs to altitude in a loiter near home: when the straight climb-out
is too long or not clear, NAV_TAKEOFF to an entry height and NAV_LOITER_TO_ALT placed clear
of the threats, the zones and the terrain; checked as flown (the cylinder at the flown
radius, the terrain under the rising profile, the exit line), refused when nothing fits,
exported for ArduPlane and PX4 and flown by both firmware models as planned."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mission_planner.firmware import Firmware, profile_of
from mission_planner.firmware.storage import MISSION
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.model import MavCmd
from mission_planner.path.climb import (
    CAPTURE_FRACTION,
    EXIT_MARGIN_CAP_DEG,
    LEAD_IN_RADII,
    check_takeoff,
    plan_takeoff,
    roll_allowance_m,
)
from mission_planner.path.takeoff import ClimbOut, check_climb_out, plan_climb_out
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import load_scenario, parse_scenario

from helpers import MISSIONS

# A hand-made start over home at 1500 m (1002.5 m above it), then north-east.
WAYPOINTS_M = np.array([[0.0, 0.0, 1500.0], [1000.0, 1500.0, 1400.0], [2000.0, 3000.0, 1450.0]])


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(MISSIONS / "paper.yaml")


def _with(scenario: Scenario, **changes: Any) -> Scenario:
    data = scenario.model_dump(mode="json")
    for key, value in changes.items():
        data[key] = value
    return parse_scenario(data, source="t.yaml")


def _spiral(co: ClimbOut | None) -> Any:
    assert co is not None and co.spiral is not None
    return co.spiral


@pytest.mark.slow
def test_a_long_straight_climb_is_replaced_by_a_spiral_near_home(paper: Scenario) -> None:
    straight = plan_climb_out(paper, WAYPOINTS_M)
    assert straight is not None and straight.takeoff_length_m > 14_000  # 1002.5 m at 4 deg
    co = plan_takeoff(paper, WAYPOINTS_M)
    sp = _spiral(co)
    assert co is not None
    assert co.takeoff_length_m <= paper.mission.takeoff.straight_climb_limit_m
    # NAV_TAKEOFF completes on the runway line before the circle, and even the latest
    # completion (the roll allowance) is inside the flown circle.
    end = np.array(co.takeoff_end_m[:2])
    late = (math.hypot(*end) + roll_allowance_m(paper)) * end / math.hypot(*end)
    assert math.hypot(*(late - sp.center_m)) <= CAPTURE_FRACTION * sp.flown_radius_m + 1e-6
    # The exit tangent runs into the first waypoint along the first leg, from at least
    # LEAD_IN_RADII flown radii before it.
    leg = WAYPOINTS_M[1, :2] - WAYPOINTS_M[0, :2]
    lead = WAYPOINTS_M[0, :2] - np.array(sp.exit_m)
    assert float(leg[0] * lead[1] - leg[1] * lead[0]) / (
        np.hypot(*leg) * np.hypot(*lead)
    ) == pytest.approx(0.0, abs=1e-6)
    assert float(leg @ lead) > 0 and np.hypot(*lead) >= LEAD_IN_RADII * sp.flown_radius_m - 1e-6
    assert co.arrival_turn_deg == 0.0
    assert sp.entry_altitude_m == co.takeoff_altitude_m
    assert sp.altitude_m == WAYPOINTS_M[0, 2]
    assert math.hypot(*sp.center_m) + sp.flown_radius_m < 3000.0
    # The climb the spiral is planned at, and so its turns.
    climb = sp.altitude_m - sp.entry_altitude_m
    turns = (
        climb
        / (sp.climb_rate_m_s / paper.vehicle.cruise_speed_m_s)
        / (2 * math.pi * sp.flown_radius_m)
    )
    assert sp.turns == pytest.approx(turns, rel=0.02)
    report = check_takeoff(co, paper)
    assert report.passed
    assert {e.quantity for e in report.entries} >= {
        "takeoff_spiral_clearance", "takeoff_straight_length", "takeoff_threat_clearance",
        "takeoff_capture_distance", "takeoff_arrival_turn",
    }  # fmt: skip


@pytest.mark.slow
def test_the_spiral_is_moved_off_a_threat_placed_where_it_would_be(paper: Scenario) -> None:
    first = _spiral(plan_takeoff(paper, WAYPOINTS_M))
    s = paper.scale
    threat = {"center": [first.center_m[0] / s, first.center_m[1] / s], "radius": 300 / s,
              "level": 5}  # fmt: skip
    data = paper.model_dump(mode="json")
    threatened = _with(paper, threats=[*data["threats"], threat])
    co = plan_takeoff(threatened, WAYPOINTS_M)
    sp = _spiral(co)
    margin = paper.vehicle.threat_margin_m
    gap = math.hypot(*np.subtract(sp.center_m, first.center_m)) - sp.flown_radius_m - 300.0
    assert gap >= margin
    assert check_takeoff(co, threatened).passed
    # The first spiral, checked against the new threat, fails on it.
    old = plan_takeoff(paper, WAYPOINTS_M)
    failed = check_takeoff(old, threatened).failures
    assert any(e.quantity == "takeoff_threat_clearance" and e.threat == 6 for e in failed)


def test_a_threat_on_the_exit_line_fails_the_check(paper: Scenario) -> None:
    co = plan_takeoff(paper, WAYPOINTS_M)
    sp = _spiral(co)
    middle = (np.array(sp.exit_m) + WAYPOINTS_M[0, :2]) / 2
    s = paper.scale
    data = paper.model_dump(mode="json")
    threat = {"center": [middle[0] / s, middle[1] / s], "radius": 20 / s, "level": 5}
    report = check_takeoff(co, _with(paper, threats=[*data["threats"], threat]))
    assert any(e.quantity == "takeoff_threat_clearance" and e.threat == 6
               for e in report.failures)  # fmt: skip


def test_terrain_rising_on_the_runway_heading_forces_a_spiral(paper: Scenario) -> None:
    # A runway heading 155 (clear of the paper's ground near home), long straight climbs
    # allowed, and a hill 3 km along it: the straight climb-out meets it; the spiral
    # climbs before it.
    s = paper.scale
    data = paper.model_dump(mode="json")
    terrain = data["terrain"]
    heading = 155.0
    hill = 3000.0 * np.array([math.sin(math.radians(heading)), math.cos(math.radians(heading))])
    top = paper.frame.home.altitude_m  # a peak's height is AMSL
    terrain["peaks"] = [{"center": list(hill / s), "height": (top + 600.0) / s,
                         "spread": [300.0 / s, 300.0 / s]}]  # fmt: skip
    hilly = _with(
        paper,
        terrain=terrain,
        mission={"takeoff": {"heading_deg": heading, "max_straight_climb_m": 20000.0}},
    )
    straight = plan_climb_out(hilly, WAYPOINTS_M)
    failed = {e.quantity for e in check_climb_out(straight, hilly).failures}
    assert "takeoff_climb_clearance" in failed
    co = plan_takeoff(hilly, WAYPOINTS_M)
    assert co is not None and co.heading_deg == heading
    _spiral(co)
    report = check_takeoff(co, hilly)
    assert report.passed, report.table(failures_only=True)
    # The same spiral over a hill under its circle: the rising profile fails.
    sp = _spiral(co)
    centre = [sp.center_m[0] / s, sp.center_m[1] / s]
    spread = [600.0 / s, 600.0 / s]
    terrain["peaks"] = [{"center": centre, "height": (top + 800.0) / s, "spread": spread}]
    under = _with(hilly, terrain=terrain)
    assert "takeoff_spiral_clearance" in {e.quantity for e in check_takeoff(co, under).failures}


@pytest.mark.slow
def test_nothing_fits_is_the_straight_climb_out_noted_and_failed(paper: Scenario) -> None:
    # A ring of threats round home 1.5 km out: no spiral's exit line reaches the start
    # outside it clear of them.
    s = paper.scale
    ring = [
        {"center": [1500 * math.sin(a) / s, 1500 * math.cos(a) / s], "radius": 700 / s,
         "level": 5}
        for a in np.radians(np.arange(0, 360, 30))
    ]  # fmt: skip
    far = WAYPOINTS_M + np.array([6000.0, 6000.0, 0.0])
    boxed = _with(paper, threats=ring)
    co = plan_takeoff(boxed, far)
    assert co is not None and co.spiral is None
    assert "no spiral climb near home fits" in co.note
    # Under the default limit the long straight climb is flown, noted; a limit the
    # scenario gives is a check it fails.
    length = next(
        e for e in check_takeoff(co, boxed).entries if e.quantity == "takeoff_straight_length"
    )
    assert not length.passed and not length.blocking
    asked = _with(boxed, mission={"takeoff": {"max_straight_climb_m": 2000.0}})
    failed = {e.quantity for e in check_takeoff(plan_takeoff(asked, far), asked).failures}
    assert "takeoff_straight_length" in failed


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
@pytest.mark.slow
def test_the_spiral_is_exported_as_takeoff_then_loiter_to_alt(
    paper: Scenario, firmware: str
) -> None:
    scenario = _with(paper, mission={"firmware": firmware})
    co = plan_takeoff(scenario, WAYPOINTS_M)
    sp = _spiral(co)
    mission = build_mission_from(scenario, WAYPOINTS_M)
    items = list(mission.mission_items)
    commands = [int(i.command) for i in items]
    assert commands[:4] == [MavCmd.NAV_TAKEOFF, MavCmd.DO_CHANGE_SPEED,
                            MavCmd.NAV_LOITER_TO_ALT, MavCmd.NAV_WAYPOINT]  # fmt: skip
    home_z = scenario.frame.home.altitude_m
    takeoff, _, loiter = items[:3]
    assert takeoff.altitude_m == pytest.approx(sp.entry_altitude_m - home_z, abs=0.01)
    assert loiter.altitude_m == pytest.approx(sp.altitude_m - home_z, abs=0.01)
    assert loiter.param2 == (sp.radius_m if sp.clockwise else -sp.radius_m)
    assert loiter.param4 == 1.0  # xtrack: the next leg from the exit
    centre = scenario.frame.geo.to_local([loiter.latitude_deg, loiter.longitude_deg, 0.0])
    assert centre[:2] == pytest.approx(sp.center_m, abs=0.01)
    # What the firmware keeps of the item: the radius and its sign, the xtrack flag (and
    # PX4 its heading-required flag).
    profile = profile_of(Firmware(firmware))
    kept = profile.kept(int(loiter.command), int(loiter.frame), MISSION, fixed_wing=True)
    assert kept.params[1].stored(loiter.param2) == loiter.param2
    assert kept.params[3].stored(1.0) == 1.0
    if firmware == "px4":
        assert loiter.param1 == 1.0 and kept.params[0].stored(1.0) == 1.0


def _fly(scenario: Scenario) -> tuple[Any, Any, np.ndarray]:
    from flightsim.auto import AutoFlight, flight_setup

    co = plan_takeoff(scenario, WAYPOINTS_M)
    sp = _spiral(co)
    mission = build_mission_from(scenario, WAYPOINTS_M)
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
    return sp, flight, np.array(rows)


@pytest.mark.slow
@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_each_firmware_model_flies_the_spiral_no_wider_slower_or_later_than_planned(
    paper: Scenario, firmware: str
) -> None:
    sp, flight, rows = _fly(_with(paper, mission={"firmware": firmware}))
    settled = rows[rows[:, 0] > rows[0, 0] + 120.0]
    assert settled[:, 1].max() <= sp.flown_radius_m + 5.0
    climbing = rows[(rows[:, 2] > sp.entry_altitude_m + 50) & (rows[:, 2] < sp.altitude_m - 50)]
    rate = np.polyfit(climbing[:, 0], climbing[:, 2], 1)[0]
    assert rate >= sp.climb_rate_m_s
    # It leaves between the planned tangent point and EXIT_MARGIN_CAP_DEG before it.
    x, y, z = flight.auto.climb_exits[0]
    centre = np.array(sp.center_m)
    a_flown = math.atan2(y - centre[1], x - centre[0])
    a_plan = math.atan2(sp.exit_m[1] - centre[1], sp.exit_m[0] - centre[0])
    early = math.degrees((a_flown - a_plan) * (1 if sp.clockwise else -1))
    early = (early + 180.0) % 360.0 - 180.0
    assert 0.0 <= early <= EXIT_MARGIN_CAP_DEG
    assert abs(z - sp.altitude_m) <= profile_of(Firmware(firmware)).loiter_alt_reached_m
    print(
        f"{firmware}: radius {settled[:, 1].mean():.0f} m (planned {sp.flown_radius_m:.0f}), "
        f"climb {rate:.2f} m/s (planned {sp.climb_rate_m_s:.2f}), exit {early:.1f} deg early"
    )


def _leg_from(start_m: tuple[float, float], bearing_deg: float) -> tuple[np.ndarray, np.ndarray]:
    b = math.radians(bearing_deg)
    leg = np.array([math.sin(b), math.cos(b)])
    first = np.array([*start_m, 1500.0])
    wps = np.array(
        [first, [*(first[:2] + 1500 * leg), 1450.0], [*(first[:2] + 3000 * leg), 1400.0]]
    )
    return leg, wps


@pytest.mark.parametrize(
    ("start_m", "bearing_deg"),
    [((0.0, 0.0), 0.0), ((0.0, 0.0), 135.0), ((0.0, 0.0), 250.0),
     ((3000.0, -2000.0), 124.0), ((3000.0, -2000.0), 80.0)],
)  # fmt: skip
@pytest.mark.slow
def test_the_exit_runs_along_the_first_leg_wherever_the_start_and_the_leg_are(
    paper: Scenario, bearing_deg: float, start_m: tuple[float, float]
) -> None:
    # A start over home in any direction, or 3.6 km from it with the first leg away from
    # home: the spiral is near home, the latest take-off completion inside it, and the
    # exit line into the start along the first leg (or within the arrival turn the check
    # allows, vehicle.max_turn_deg).
    leg, wps = _leg_from(start_m, bearing_deg)
    first = wps[0]
    scenario = _with(paper, threats=[])
    co = plan_takeoff(scenario, wps)
    sp = _spiral(co)
    assert co is not None
    report = check_takeoff(co, scenario)
    assert report.passed, report.table(failures_only=True)
    limit = scenario.mission.takeoff.straight_climb_limit_m
    assert math.hypot(*sp.center_m) <= limit + 2 * sp.flown_radius_m
    lead = first[:2] - np.array(sp.exit_m)
    angle = math.degrees(math.atan2(float(leg[0] * lead[1] - leg[1] * lead[0]), float(leg @ lead)))
    assert abs(angle) == pytest.approx(co.arrival_turn_deg, abs=1e-6)
    assert co.arrival_turn_deg <= scenario.vehicle.max_turn_deg
    capture = next(e for e in report.entries if e.quantity == "takeoff_capture_distance")
    assert capture.value <= sp.flown_radius_m


def test_a_far_start_whose_first_leg_comes_back_past_home_is_refused(paper: Scenario) -> None:
    # 3.6 km out, the first leg heading north: an exit into it along the leg would need a
    # circle 2.6 km or more from home, one near home a 124-degree turn onto the leg.
    _, wps = _leg_from((3000.0, -2000.0), 0.0)
    scenario = _with(paper, threats=[], mission={"takeoff": {"max_straight_climb_m": 2000.0}})
    co = plan_takeoff(scenario, wps)
    assert co is not None and co.spiral is None and "no spiral climb near home fits" in co.note
    assert not check_takeoff(co, scenario).passed


def test_a_late_take_off_outside_the_circle_fails_the_capture_check(paper: Scenario) -> None:
    # The same spiral after a runway whose roll allowance reaches past the circle (a
    # faster vehicle rolls farther): its capture is refused.
    co = plan_takeoff(paper, WAYPOINTS_M)
    assert co is not None and check_takeoff(co, paper).passed
    fast = _with(paper, vehicle={**paper.vehicle.model_dump(mode="json"), "cruise_speed_m_s": 60.0})
    failed = {e.quantity for e in check_takeoff(co, fast).failures}
    assert "takeoff_capture_distance" in failed
