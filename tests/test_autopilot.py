"""The ArduPlane AUTO model's laws against hand-computed values (no JSBSim here)."""

from __future__ import annotations

import math

import pytest

from flightsim.autopilot import (
    COURSE_LOCK_DELAY_S,
    AutoMode,
    AutopilotParams,
    HeightDemand,
    L1Controller,
    NavCommand,
    l1_distance,
    loiter_radius,
    turn_distance,
)

G = 9.80665


@pytest.fixture
def defaults() -> AutopilotParams:
    return AutopilotParams.of({})


def test_the_defaults_are_arduplanes(defaults):
    # NAVL1_PERIOD 17, NAVL1_DAMPING 0.75, WP_RADIUS 90, TECS 5 s / 5 m/s / 3 s.
    assert (defaults.l1_period_s, defaults.l1_damping, defaults.wp_radius_m) == (17, 0.75, 90)
    assert defaults.tecs_time_const_s == 5 and defaults.tecs_climb_max_m_s == 5
    assert defaults.tecs_hdem_tconst_s == 3 and defaults.roll_limit_deg == 45


def test_l1_distance_grows_with_ground_speed(defaults):
    # L1 = damping x period x V / pi: 0.75 x 17 x 45 / pi = 182.6 m.
    assert l1_distance(defaults, 45.0) == pytest.approx(0.75 * 17 * 45 / math.pi)


@pytest.mark.parametrize(
    ("eas2tas", "speed", "angle", "expected"),
    [
        (1.0, 45.0, 90.0, 90.0),  # WP_RADIUS, under the L1 distance
        (1.2, 45.0, 120.0, 90 * 1.44),  # scaled by (TAS/EAS)^2, a turn over 90 counts as 90
        (1.0, 45.0, 45.0, 45.0),  # in proportion under 90 degrees
        (1.0, 15.0, 90.0, 0.75 * 17 * 15 / math.pi),  # capped at L1 (60.9 m at 15 m/s)
    ],
)
def test_turn_distance(defaults, eas2tas, speed, angle, expected):
    assert turn_distance(defaults, eas2tas, speed, angle) == pytest.approx(expected)


def test_loiter_radius_without_a_bank_limit_scales_with_altitude(defaults):
    assert loiter_radius(defaults, 400.0, 1.1, 40.0) == pytest.approx(400 * 1.21)


def test_loiter_radius_with_a_bank_limit_is_the_larger_of_the_two():
    p = AutopilotParams.of({"NAVL1_LIM_BANK": 30.0})
    sea_level = 40.0**2 / (G * math.tan(math.radians(30)))  # 282.6 m
    # The item's radius is larger than the bank needs: flown as it is.
    assert loiter_radius(p, 429.0, 1.1, 40.0) == pytest.approx(429.0)
    # A small radius: the bank limit's, scaled.
    assert loiter_radius(p, 300.0, 1.1, 40.0) == pytest.approx(max(sea_level * 1.21, 300))
    # An item radius below the sea-level radius: plain altitude scaling.
    assert loiter_radius(p, 200.0, 1.1, 40.0) == pytest.approx(200 * 1.21)


def test_l1_steers_back_to_the_line_from_either_side(defaults):
    l1 = L1Controller(defaults)
    # Line from (0, 0) due north; positions and velocities north-east.
    east = l1.waypoint((0.0, 0.0), (1000.0, 0.0), (100.0, 50.0), (45.0, 0.0), 0.0, 0.1)
    west = L1Controller(defaults).waypoint(
        (0.0, 0.0), (1000.0, 0.0), (100.0, -50.0), (45.0, 0.0), 0.0, 0.1
    )
    assert east < 0 < west  # east of the line: accelerate left (west), and the mirror
    assert east == pytest.approx(-west)
    # K V^2 / L1 sin(asin(xtrack / L1)) = K V^2 xtrack / L1^2 when heading along the line.
    k = 4 * 0.75**2
    length = l1_distance(defaults, 45.0)
    assert west == pytest.approx(k * 45**2 * 50 / length**2, rel=1e-6)
    assert l1.crosstrack_m == pytest.approx(-50.0)


def test_l1_capture_angle_is_limited_to_45_degrees(defaults):
    far = L1Controller(defaults).waypoint(
        (0.0, 0.0), (5000.0, 0.0), (100.0, -2000.0), (45.0, 0.0), 0.0, 0.1
    )
    k = 4 * 0.75**2
    length = l1_distance(defaults, 45.0)
    assert far == pytest.approx(k * 45**2 / length * math.sin(math.radians(45)), rel=1e-3)


def test_loiter_on_the_circle_demands_the_centripetal_acceleration(defaults):
    l1 = L1Controller(defaults)
    # On a 400 m circle round the origin, at its north point, flying east: clockwise.
    demand = l1.loiter((0.0, 0.0), 400.0, True, (400.0, 0.0), (0.0, 45.0), math.pi / 2)
    assert l1.on_circle
    assert demand == pytest.approx(45.0**2 / 400.0, rel=1e-6)


def test_height_demand_is_rate_limited_then_lagged(defaults):
    shaping = HeightDemand(defaults)
    shaping.reset(1000.0)
    dt = 0.1
    for _ in range(10):  # a 100 m step: at most 5 m/s after the rate limit
        filtered, _ = shaping.update(1100.0, dt)
    assert shaping.rate_limited == pytest.approx(1000.0 + 5.0 * 0.95, abs=0.3)
    assert filtered < shaping.rate_limited
    # On a steady 2 m/s ramp the lag settles at rate x HDEM_TCONST (6 m).
    shaping.reset(1000.0)
    for k in range(1, 600):
        filtered, rate = shaping.update(1000.0 + 2.0 * k * dt, dt)
    demand = 1000.0 + 2.0 * 599 * dt
    assert demand - filtered == pytest.approx(2.0 * 3.0, rel=0.05)
    assert rate == pytest.approx(2.0, rel=0.05)  # the discrete filter: (T + dt) / T


def _mode(values: dict[str, float], *commands: NavCommand, error: float = 0.0) -> AutoMode:
    return AutoMode(
        commands=commands,
        params=AutopilotParams.of(values),
        home_m=(0.0, 0.0, 100.0),
        runway_heading_rad=0.0,
        cruise_eas_m_s=20.0,
        course_error_rad=error,
    )


@pytest.mark.parametrize(
    ("slope_min", "to_z", "expected_mid"),
    [
        (15.0, 120.0, 110.0),  # 20 m >= ALT_SLOPE_MIN: sloped along the leg
        (15.0, 112.0, 112.0),  # 12 m < ALT_SLOPE_MIN: demanded at once
        (12.0, 112.0, 106.0),  # ALT_SLOPE_MIN lowered to 12 (mission.param): sloped
        (0.0, 120.0, 120.0),  # 0: never sloped
        (15.0, 80.0, 90.0),  # descents alike
    ],
)
def test_the_glide_slope_and_alt_slope_min(slope_min: float, to_z: float, expected_mid: float):
    target = NavCommand(kind="waypoint", seq=1, x_m=0.0, y_m=1000.0, z_m=to_z)
    mode = _mode({"ALT_SLOPE_MIN": slope_min}, target)
    mode.prev = (0.0, 0.0, 100.0)
    assert mode._height_along(target, 0.0, 500.0) == pytest.approx(expected_mid)
    assert mode._height_along(target, 0.0, 1000.0) == pytest.approx(to_z)


def test_the_take_off_course_is_locked_2_s_past_5_m_s_off_by_the_course_error():
    """ArduPlane holds the runway until it locks its course from the GPS (2 s after the
    ground speed passes 5 m/s), then the course locked, here the runway plus the error."""
    error = math.radians(0.55)
    takeoff = NavCommand(kind="takeoff", seq=1, x_m=0.0, y_m=0.0, z_m=400.0, pitch_deg=10.0)
    mode = _mode({}, takeoff, error=error)
    dt = 0.1

    def steer(speed: float) -> float:
        demand = mode.update(
            x=0.0, y=0.0, z=100.0, v_east=0.0, v_north=speed, yaw=0.0, pitch=0.0,
            airborne=False, eas2tas=1.0, dt=dt,
        )  # fmt: skip
        assert demand.on_ground_steer is not None
        return demand.on_ground_steer

    assert all(steer(4.0) == 0.0 for _ in range(50))  # slow: the runway heading
    lock = round(COURSE_LOCK_DELAY_S / dt)
    assert all(steer(6.0) == 0.0 for _ in range(lock - 1))
    assert steer(6.0) == pytest.approx(error)  # locked: the course error from now on
    assert steer(3.0) == pytest.approx(error)  # and kept
    assert mode.held_course_rad == pytest.approx(error)
