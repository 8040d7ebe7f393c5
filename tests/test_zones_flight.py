"""Zones in the phases around the legs and in the flight: the climb-out, the loiter, the
RTL line home and the land approach checked against them; a flown track scored against
them and against the polygon geofence; and the loiter radius the checks use, the one
ArduPlane flies."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
import shapely

from flightsim.score import Fence, fence_entries, zone_depths
from mission_planner.firmware.ardupilot import commanded_loiter_radius_m
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.model import MavCmd
from mission_planner.path.ending import (
    TURN_EFFICIENCY,
    check_ending,
    check_fence_failsafe,
    choose_ending,
    circle_at,
    failsafe_summary,
    flown_loiter_radius_m,
    loiter_radii,
    place_loiter,
)
from mission_planner.path.flyable import smooth_path
from mission_planner.path.takeoff import check_climb_out, plan_climb_out
from mission_planner.world.scenario import Scenario
from mission_planner.world.scenario_file import parse_scenario
from mission_planner.world.zones import ZoneSpec, ZonesSpec, scenario_zones

from helpers import ZONES_HOME, zones_field

HOME = ZONES_HOME
# East 3 km, then north-east to the goal: the straight line home runs back diagonally.
PATH = np.array([[0.0, 0.0, 900.0], [3000.0, 500.0, 900.0], [4000.0, 2000.0, 900.0],
                 [4000.0, 4000.0, 900.0]])  # fmt: skip


def scenario_data(**over: Any) -> dict[str, Any]:
    return zones_field("zones-flight", **over)


@pytest.fixture(scope="module")
def field() -> Scenario:
    return parse_scenario(scenario_data(), source="zones-flight.yaml")


def box(scenario: Scenario, x0: float, y0: float, x1: float, y1: float) -> tuple:
    """A rectangle in local metres as a zone polygon (latitude, longitude)."""
    corners = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], dtype=float)
    geo = scenario.frame.geo.to_geodetic(corners)
    return tuple((float(lat), float(lon)) for lat, lon, _ in geo)


def with_zones(scenario: Scenario, *zones: ZoneSpec, **mission: Any) -> Scenario:
    out = scenario.model_copy(update={"zones": ZonesSpec(items=zones)})
    if mission:
        spec = scenario.mission.model_dump(mode="json")
        data = {**scenario.model_dump(mode="json"), "mission": {**spec, **mission}}
        data["zones"] = None
        out = parse_scenario(data).model_copy(update={"zones": ZonesSpec(items=zones)})
    return out


# ------------------------------------------------------------------------ the ending


def test_an_rtl_across_a_no_fly_polygon_falls_back_to_the_loiter_naming_it(field) -> None:
    rtl = with_zones(field, end={"behaviour": "rtl"})
    assert choose_ending(PATH, rtl).chosen == "rtl"  # nothing in the way yet
    # A no-fly box on the diagonal home (the path itself, east then north, passes by it).
    zone = ZoneSpec(name="depot", kind="no_fly", polygon=box(field, 1500, 1500, 2500, 2500))
    blocked = with_zones(field, zone, end={"behaviour": "rtl"})
    ending = choose_ending(PATH, blocked)
    assert (ending.requested, ending.chosen) == ("rtl", "loiter")
    assert "crosses no-fly zone Z1 (depot)" in ending.reason
    assert ending.home is not None and ending.home.zone_clearance_m[0] < -1000  # 1.4 km inside
    report = check_ending(PATH, blocked)
    assert report.passed  # the loiter flown instead is clear; the line home is a note
    note = next(e for e in report.notes if e.quantity == "rtl_zone_clearance")
    assert note.threat == 0 and not note.passed
    mission = build_mission_from(blocked, PATH)
    assert MavCmd.NAV_RETURN_TO_LAUNCH not in [i.command for i in mission.items]
    # Below the zone's ceiling only: the line home at 900 m flies over it.
    low = zone.model_copy(update={"ceiling_m": 700.0})
    assert choose_ending(PATH, with_zones(field, low, end={"behaviour": "rtl"})).chosen == "rtl"
    # A threat zone on the line counts as a threat does (with the margin).
    radar = ZoneSpec(name="radar", kind="threat", level=3.0, polygon=zone.polygon)
    threat = choose_ending(PATH, with_zones(field, radar, end={"behaviour": "rtl"}))
    assert threat.chosen == "loiter" and "threat zone Z1 (radar)" in threat.reason


def test_a_loiter_candidate_inside_a_zone_is_avoided(field) -> None:
    tangent = place_loiter(PATH, field)  # clear field: tangent to the final leg, east of it
    cx, cy = tangent.center_m
    assert cx > 4000 and tangent.zone_clearance_m == ()
    # A camp on the far side of that circle, east of its centre.
    far = cx + tangent.radius_m
    zone = ZoneSpec(
        name="camp", kind="no_fly", polygon=box(field, far - 100, cy - 100, far + 100, cy + 100)
    )
    zoned = with_zones(field, zone)
    circle = place_loiter(PATH, zoned)
    assert circle.center_m != tangent.center_m
    assert circle.zone_clearance_m[0] >= zoned.vehicle.threat_margin_m
    centre = shapely.Point(circle.center_m)
    annulus = centre.buffer(circle.outer_radius_m).difference(centre.buffer(circle.radius_m))
    assert annulus.distance(scenario_zones(zoned)[0].shape) >= zoned.vehicle.threat_margin_m - 1
    assert check_ending(PATH, zoned).passed
    # The tangent circle itself would fail, naming the zone.
    at_tangent = circle_at(tangent.center_m, tangent.radius_m, 900.0, zoned)
    assert at_tangent.zone_clearance_m[0] < 0
    # Every candidate inside the zone: the check fails, naming zone Z1.
    big = ZoneSpec(name="all", kind="no_fly", polygon=box(field, 2000, 2000, 6000, 6000))
    report = check_ending(PATH, with_zones(field, big))
    failed = [e for e in report.failures if e.quantity == "loiter_zone_clearance"]
    assert [e.threat for e in failed] == [0]


def test_the_loiter_is_held_clear_out_to_the_radius_it_is_flown_at(field) -> None:
    # A zone 105 m outside the exported circle: clear of it by the margin at the exported
    # radius, but not at the radius ArduPlane flies it (about 11 m wider).
    radius = 429.0
    radii = loiter_radii(field, radius, 900.0)
    assert radii.exported_m == radius and radii.commanded_m == radius
    assert radius + 5 < radii.flown_m < radius + 20
    edge = radius + 105.0
    zone = ZoneSpec(kind="no_fly", polygon=box(field, edge, -200, edge + 300, 200))
    circle = circle_at((0.0, 0.0), radius, 900.0, with_zones(field, zone))
    assert circle.flown_radius_m == pytest.approx(radii.flown_m)
    assert circle.zone_clearance_m[0] == pytest.approx(edge - radii.flown_m, abs=0.5)
    assert circle.zone_clearance_m[0] < field.vehicle.threat_margin_m


def test_a_land_approach_through_a_zone_fails_naming_it(field) -> None:
    land = with_zones(field, end={"behaviour": "land"})
    assert not [e for e in check_ending(PATH, land).entries if "zone" in e.quantity]
    zone = ZoneSpec(name="school", kind="no_fly", polygon=box(field, 1500, 1500, 2500, 2500))
    report = check_ending(PATH, with_zones(field, zone, end={"behaviour": "land"}))
    failed = [e for e in report.failures if e.quantity == "land_zone_clearance"]
    assert [e.threat for e in failed] == [0] and failed[0].value < 0


def test_the_fence_failsafe_names_the_zones_its_line_home_crosses(field) -> None:
    # A wedge pointing home from beside the last leg: the breach likeliest where the path
    # passes 100 m from it, and the line home from there runs down its length.
    corners = np.array([[3900, 3400, 0], [3900, 3600, 0], [2000, 1500, 0]], dtype=float)
    wedge = tuple((float(a), float(b)) for a, b, _ in field.frame.geo.to_geodetic(corners))
    zoned = with_zones(field, ZoneSpec(name="wedge", kind="no_fly", polygon=wedge))
    smooth = smooth_path(PATH, zoned).points_enu_m
    report = check_fence_failsafe(smooth, zoned)
    notes = [e for e in report.entries if e.quantity == "fence_rtl_zone_clearance"]
    assert [e.threat for e in notes] == [0] and not notes[0].passed
    assert "crosses zone(s) Z1" in failsafe_summary(report)
    assert check_fence_failsafe(smooth, field).entries == ()  # no threats, no zones: no fence


# ----------------------------------------------------------------------- the take-off


def test_a_runway_whose_climb_out_crosses_a_no_fly_polygon_fails_naming_it(field) -> None:
    # Taking off east: the 5.7 km climb to 400 m above home runs through the box.
    zone = ZoneSpec(name="village", kind="no_fly", polygon=box(field, 2000, -800, 3000, 800))
    runway = with_zones(field, zone, takeoff={"heading_deg": 90.0})
    climb_out = plan_climb_out(runway, PATH)
    assert climb_out is not None and not climb_out.chosen
    report = check_climb_out(climb_out, runway)
    failed = [e for e in report.failures if e.quantity == "takeoff_zone_clearance"]
    assert [e.threat for e in failed] == [0] and failed[0].value < -900  # 1 km inside
    # The same without the zone passes: the failure is the zone's.
    clear = with_zones(field, takeoff={"heading_deg": 90.0})
    assert check_climb_out(plan_climb_out(clear, PATH), clear).passed


def test_a_chosen_heading_avoids_a_no_fly_polygon_across_the_best_climb_out(field) -> None:
    free = with_zones(field, takeoff={"enabled": True})
    best = plan_climb_out(free, PATH)
    assert best is not None and best.chosen
    # A box across the best heading's climb: another heading is chosen, and it is clear.
    u = np.array(
        [math.sin(math.radians(best.heading_deg)), math.cos(math.radians(best.heading_deg))]
    )
    mid = 0.5 * best.takeoff_length_m * u
    town = box(field, mid[0] - 600, mid[1] - 600, mid[0] + 600, mid[1] + 600)
    zone = ZoneSpec(name="town", kind="no_fly", polygon=town)
    zoned = with_zones(field, zone, takeoff={"enabled": True})
    climb_out = plan_climb_out(zoned, PATH)
    assert climb_out is not None and climb_out.heading_deg != best.heading_deg
    report = check_climb_out(climb_out, zoned)
    assert report.passed
    entry = next(e for e in report.entries if e.quantity == "takeoff_zone_clearance")
    assert entry.threat == 0 and entry.value >= zoned.vehicle.threat_margin_m
    line = shapely.LineString(climb_out.points_m[:, :2])
    assert line.distance(scenario_zones(zoned)[0].shape) >= zoned.vehicle.threat_margin_m - 1e-6


# ------------------------------------------------------------------- the loiter radius


def test_the_flown_loiter_radius_is_where_the_circle_law_settles() -> None:
    # The paper's 429 m loiter at 45 m/s: Kx = (2 pi / 17)^2, (1 / 0.75 - 1) V^2 = 675,
    # e = (-429 + sqrt(429^2 + 4 * 675 / Kx)) / 2 = 11.2 m (the flight: 441 m).
    kx = (2 * math.pi / 17.0) ** 2
    expected = 429 + (-429 + math.sqrt(429**2 + 4 * 675 / kx)) / 2
    flown = flown_loiter_radius_m(429.0, speed_m_s=45.0, roll_limit_deg=45.0)
    assert flown == pytest.approx(expected, rel=1e-12) and flown == pytest.approx(440.2, abs=0.1)
    # The steady state balances: eta (Kx e + V^2 / R_flown) = V^2 / R_flown.
    e = flown - 429.0
    assert TURN_EFFICIENCY * (kx * e + 45**2 / flown) == pytest.approx(45**2 / flown)
    # A coordinated airframe flies the circle commanded; a low bank limit holds it wider.
    assert (
        flown_loiter_radius_m(429.0, speed_m_s=45.0, roll_limit_deg=45.0, turn_efficiency=1.0)
        == 429.0
    )
    tight = 45.0**2 / (0.75 * 9.80665 * math.tan(math.radians(20.0)))
    assert flown_loiter_radius_m(429.0, speed_m_s=45.0, roll_limit_deg=20.0) == pytest.approx(tight)


def test_the_commanded_loiter_radius_is_the_flights(field) -> None:
    """One implementation: the flight's autopilot (its NAVL1_LIM_BANK passed through)
    commands the radius the checks predict, as hand-computed."""
    from flightsim.airframes import C172P, J3CUB
    from flightsim.autopilot import AutopilotParams, loiter_radius

    assert C172P.turn_efficiency == J3CUB.turn_efficiency == TURN_EFFICIENCY
    for bank in (0.0, 30.0, 60.0):
        params = AutopilotParams.of({"NAVL1_LIM_BANK": bank})
        for radius, ratio, eas in ((429.0, 1.08, 42.0), (150.0, 1.2, 45.0), (800.0, 1.0, 30.0)):
            ours = commanded_loiter_radius_m(
                radius, eas2tas=ratio, airspeed_eas_m_s=eas, loiter_bank_deg=bank
            )
            assert ours == pytest.approx(loiter_radius(params, radius, ratio, eas), rel=1e-12)
    # By hand: NAVL1_LIM_BANK 0 scales by (TAS/EAS)^2; 30 deg at 45 m/s needs 357.6 m, more
    # than the 150 m asked, so that is scaled too; 60 deg at 42 m/s needs 103.9 m (121.1 m
    # scaled), less than the 429 m asked, which holds.
    assert loiter_radius(AutopilotParams.of({"NAVL1_LIM_BANK": 0.0}), 429.0, 1.08, 42.0) == (
        pytest.approx(429.0 * 1.08**2)
    )
    assert loiter_radius(AutopilotParams.of({"NAVL1_LIM_BANK": 30.0}), 150.0, 1.2, 45.0) == (
        pytest.approx(150.0 * 1.44)
    )
    assert loiter_radius(AutopilotParams.of({"NAVL1_LIM_BANK": 60.0}), 429.0, 1.08, 42.0) == 429.0
    # Without NAVL1_LIM_BANK (PX4 sets none) the radius grows as (TAS/EAS)^2.
    px4 = parse_scenario(scenario_data(mission={"firmware": "px4"}))
    radii = loiter_radii(px4, 429.0, 1500.0)
    assert radii.commanded_m > 429.0 * 1.1


# --------------------------------------------------------------------- the flown checks


def test_zone_depths_and_polygon_fence_breaches(field) -> None:
    zone = ZoneSpec(name="box", kind="no_fly", ceiling_m=1000.0, polygon=box(field, 0, 0, 100, 100))
    area = ZoneSpec(name="area", kind="inclusion", polygon=box(field, -500, -500, 500, 500))
    zones = scenario_zones(with_zones(field, zone, area))
    # In and out of the box at 900 m, then over it at 1100 m, then out of the area.
    track = np.array(
        [[-50, 50, 900], [30, 50, 900], [50, 50, 900], [150, 50, 900],
         [50, 50, 1100], [600, 50, 900], [700, 50, 900], [0, 0, 900]],
        dtype=float,
    )  # fmt: skip
    depth = zone_depths(track, zones)
    np.testing.assert_allclose(depth[:, 0], [-50, 30, 50, -50, -np.inf, -500, -600, 0], atol=1e-3)
    np.testing.assert_allclose(
        depth[:, 1], [-450, -450, -450, -350, -450, 100, 200, -500], atol=1e-3
    )
    fences = (
        Fence(inclusion=False, circle_m=(0.0, 0.0, 20.0)),
        Fence(inclusion=False, vertices_m=zones[0].vertices_m),
        Fence(inclusion=True, vertices_m=zones[1].vertices_m),
        Fence(inclusion=True, circle_m=(0.0, 0.0, 650.0)),
    )
    # A fence has no band: the pass over the box at 1100 m enters it too.
    entries = fence_entries(track, fences)
    assert entries.tolist() == [0, 1, 0, 0, 1, 1, 1, 1]
    assert fence_entries(track, ()).tolist() == [0] * len(track)


@pytest.mark.slow
def test_a_flight_through_a_no_fly_polygon_fails_with_its_seconds_inside(field) -> None:
    """The mission built across a no-fly box (the handmade path ignores it): the flight
    enters it on the first leg, for about 300 m at 45 m/s, and breaches its fence."""
    from flightsim.score import score
    from flightsim.settings import SimulationSpec
    from flightsim.validate import fences_m, summary, validate

    zone = ZoneSpec(name="range", kind="no_fly", polygon=box(field, 1500, -200, 1800, 1000))
    zoned = with_zones(field, zone)
    mission = build_mission_from(zoned, PATH)
    fences = fences_m(mission, zoned)
    assert len(mission.fence_polygons) == 1
    assert sum(f.vertices_m is not None for f in fences) == 1
    assert sum(f.circle_m is not None for f in fences) == len(mission.fence_circles)
    result = validate(mission, zoned, SimulationSpec(aircraft="c172p"))
    report = result.report
    assert report.zones_entered == (0,)
    assert 4.0 < report.seconds_inside_zones < 10.0  # 300 m at 45 m/s: 6.7 s
    assert report.max_zone_penetration_m > 100.0
    legs = next(p for p in report.phases if p.name == "legs")
    assert legs.zones_entered == (0,) and legs.seconds_inside_zones == report.seconds_inside_zones
    assert report.fence_breaches == legs.fence_breaches == 1
    assert not report.passed
    failure = next(f for f in report.failures if f.startswith("entered zone"))
    assert "Z1 (range), no-fly" in failure and "in the legs" in failure
    record = json.loads(report.document().to_text())
    assert record["zone_exposure"]["zones_entered"] == [0]
    assert record["zone_exposure"]["zones"][0]["name"] == "range"
    phases = {p["name"]: p for p in record["phases"]}
    assert phases["legs"]["zones_entered"] == [0] and phases["ending"]["zones_entered"] == []
    said = summary(result)
    assert "zone Z1 (range) (no-fly)" in said
    # Each phase's figures with what they are measured against and the limit they are held to.
    legs_line = next(line for line in said.splitlines() if line.strip().startswith("legs "))
    assert "from the planned path" in legs_line
    assert f"min AGL {legs.min_agl_m:.0f} m (limit {zoned.vehicle.min_agl_m:g})" in legs_line
    assert f"{legs.seconds_inside_zones:.1f} s in zones" in legs_line
    assert legs_line.endswith("fence breaches (limit 0 each)")
    # The same flight scored over the scenario without the zone: nothing entered.
    again = score(result.log, result.reference_m, field)
    assert again.seconds_inside_zones == 0.0 and again.zones_entered == ()
    assert not [f for f in again.failures if f.startswith("entered zone")]
