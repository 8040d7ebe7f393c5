"""Scoring, path geometry, route reading and settings, against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from flightsim.path import FilletPath, PathTracker
from flightsim.route import route_from_mission
from flightsim.score import nearest_on_polyline, resample, threat_cost, turn_mask
from flightsim.settings import simulation_spec
from mission_planner.errors import MissionFileError, ScenarioError
from mission_planner.mission.model import Mission, MissionItem
from mission_planner.planning.cost import Problem
from mission_planner.world.scenario_file import load_scenario, parse_scenario
from mission_planner.world.terrain import Terrain

from handmade import ardupilot_mission, paper_zigzag_m
from helpers import paper_data


@pytest.fixture(scope="module")
def paper():
    return load_scenario("missions/paper.yaml")


def test_nearest_on_polyline_table():
    ref = np.array([[0, 0, 100], [100, 0, 200], [100, 100, 200]], dtype=float)
    pts = np.array([[50, 10, 0], [50, -3, 0], [110, 50, 0], [-30, 40, 0], [120, -20, 0]], float)
    d, seg, t = nearest_on_polyline(resample(ref, 7.0), pts)
    assert d == pytest.approx([10, 3, 10, 50, math.hypot(20, 20)])
    dense = resample(ref, 7.0)
    z = dense[seg, 2] + t * (dense[seg + 1, 2] - dense[seg, 2])
    assert z[0] == pytest.approx(150.0)  # halfway up the first leg


def test_resample_table():
    ref = np.array([[0, 0, 0], [5, 0, 10], [5, 0, 10], [5, 3, 40]], dtype=float)
    dense = resample(ref, 2.0)
    # 5 m in three parts, the repeated point as one part, 3 m in two parts.
    expected_xy = [[0, 0], [5 / 3, 0], [10 / 3, 0], [5, 0], [5, 0], [5, 1.5], [5, 3]]
    assert dense[:, :2] == pytest.approx(np.array(expected_xy))
    assert dense[:, 2] == pytest.approx([0, 10 / 3, 20 / 3, 10, 10, 25, 40])
    assert resample(ref[:1], 2.0).tolist() == [[0.0, 0.0, 0.0]]


@given(
    st.lists(st.tuples(*[st.floats(-1e4, 1e4)] * 3), min_size=2, max_size=12),
    st.floats(0.5, 50.0),
)
def test_resample_keeps_every_vertex_and_no_gap_above_the_step(points, step):
    ref = np.array(points, dtype=float)
    dense = resample(ref, step)
    lengths = np.hypot(*np.diff(ref[:, :2], axis=0).T)
    parts = np.maximum(np.ceil(lengths / step), 1).astype(int)
    assert len(dense) == 1 + parts.sum()
    ends = np.concatenate([[0], np.cumsum(parts)])
    np.testing.assert_allclose(dense[ends], ref, rtol=1e-12, atol=1e-9)  # every vertex kept
    gaps = np.hypot(*np.diff(dense[:, :2], axis=0).T)
    assert np.all(gaps <= step * (1 + 1e-9) + 1e-9)


@given(st.floats(-200, 200), st.floats(-50, 350))
def test_tracker_cross_track_is_the_distance_to_a_straight_leg(x, y):
    path = FilletPath.build(np.array([[0, 0, 0], [0, 300, 0]], float), 100.0)
    tracker = PathTracker(path)
    tracker.update(x, y)
    assert tracker.cross_track_m == pytest.approx(-x, abs=1e-9)  # left of a northbound leg


def test_fillet_of_a_right_angle_turn():
    path = FilletPath.build(np.array([[0, 0, 0], [0, 1000, 0], [1000, 1000, 0]], float), 200.0)
    kinds = [p.kind for p in path.pieces]
    assert kinds == [0, 1, 0]
    arc = path.pieces[1]
    assert arc.radius == pytest.approx(200.0)
    assert arc.turn == -1.0  # a right turn
    assert (arc.ax, arc.ay) == pytest.approx((200.0, 800.0))
    assert path.length_m == pytest.approx(2 * 800 + math.pi / 2 * 200)
    # The waypoint's station is the arc's midpoint, the point nearest the corner.
    x, y, _ = path.point_at(path.stations_m[1])
    assert math.hypot(x - 0, y - 1000) == pytest.approx(200 * (math.sqrt(2) - 1))
    tracker = PathTracker(path)
    tracker.update(200 - 190 / math.sqrt(2), 800 + 190 / math.sqrt(2))  # 10 m inside the arc
    # 10 m toward the centre of a right turn is 10 m right of the path (left is positive).
    assert tracker.cross_track_m == pytest.approx(-10.0)


def test_turn_mask_marks_the_fillet(paper):
    path = FilletPath.build(np.array([[0, 0, 0], [0, 2000, 0], [2000, 2000, 0]], float), 358.0)
    ref = resample(path.sample(5.0), 2.0)
    mask = turn_mask(ref, 358.0)
    mid = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(ref[:, :2], axis=0).T))])[:-1]
    arc = path.pieces[1]
    inside = (mid > arc.s0 + 30) & (mid < arc.s0 + arc.length - 30)
    far = (mid < arc.s0 - 60) | (mid > arc.s0 + arc.length + 60)
    assert mask[inside].all()
    assert not mask[far].any()


def test_threat_cost_matches_the_planner_on_straight_segments(paper):
    s = paper.scale
    # Through threat 1 (centre (15, 24), radius 9) and past the others.
    pts = np.array([[0, 0, 30], [14, 20, 30], [20, 40, 29], [65, 100, 30]], float) * s
    planner = float(Problem.from_scenario(paper).cost_terms(pts[None]).threat[0])
    ours = threat_cost([pts[i : i + 2] for i in range(len(pts) - 1)], paper)
    assert planner > 0
    assert ours == pytest.approx(planner, rel=1e-9)
    # A segment flown as a dense straight polyline costs the same.
    dense = [resample(pts[i : i + 2], 10.0) for i in range(len(pts) - 1)]
    assert threat_cost(dense, paper) == pytest.approx(planner, rel=1e-6)


def test_route_resolves_frames_and_merges_the_loiter(paper):
    pts = paper_zigzag_m(paper)
    mission = ardupilot_mission(pts, paper)
    extra = MissionItem(seq=len(mission.items), frame=3, command=17,
                        latitude_deg=mission.items[-1].latitude_deg,
                        longitude_deg=mission.items[-1].longitude_deg,
                        altitude_m=mission.items[-1].altitude_m)  # fmt: skip
    route = route_from_mission(
        Mission(items=(*mission.items, extra), planned_home=mission.planned_home), paper
    )
    assert route.points_m == pytest.approx(pts, abs=1e-3)
    assert route.seqs[0] == (3,)  # the first waypoint is the start
    assert route.seqs[-1] == (9, 10)  # the goal and the loiter on it
    assert route.waypoint_count == 8
    # AMSL and terrain-relative frames land at the same altitude.
    terrain = Terrain.of(paper)
    items = list(mission.items)
    w = items[5]
    ground = float(terrain(pts[2, 0], pts[2, 1]))
    items[5] = MissionItem(
        seq=5,
        frame=10,
        command=16,
        latitude_deg=w.latitude_deg,
        longitude_deg=w.longitude_deg,
        altitude_m=pts[2, 2] - ground,
    )
    items[6] = MissionItem(seq=6, frame=0, command=16, latitude_deg=items[6].latitude_deg,
                           longitude_deg=items[6].longitude_deg, altitude_m=pts[3, 2])  # fmt: skip
    route = route_from_mission(
        Mission(items=tuple(items), planned_home=mission.planned_home), paper
    )
    assert route.points_m[:, 2] == pytest.approx(pts[:, 2], abs=1e-6)


def test_route_refuses_a_command_it_cannot_fly(paper):
    mission = ardupilot_mission(paper_zigzag_m(paper), paper)
    items = (*mission.items[:4], MissionItem(seq=4, frame=3, command=30), *mission.items[5:])
    with pytest.raises(MissionFileError, match="command 30"):
        route_from_mission(Mission(items=items, planned_home=mission.planned_home), paper)


def test_simulation_section_errors_name_the_field(paper):
    data = paper_data()
    data["simulation"] = {"turbulence": "extreme"}
    with pytest.raises(ScenarioError, match=r"paper\.yaml: simulation\.turbulence: "):
        parse_scenario(data, source="missions/paper.yaml")  # at load time, before planning
    data["simulation"] = {"wind_sped_m_s": 3}
    with pytest.raises(ScenarioError, match=r"simulation\.wind_sped_m_s: unknown field"):
        parse_scenario(data, source="missions/paper.yaml")
    with pytest.raises(ScenarioError, match=r"paper\.yaml: simulation\.turbulence: "):
        simulation_spec(paper, turbulence="extreme")  # a command-line override
    spec = simulation_spec(paper, wind_speed_m_s=5.0, seed=None)
    assert spec.wind_speed_m_s == 5.0 and spec.seed == 1
