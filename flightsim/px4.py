"""PX4's fixed-wing mission as the flight's autopilot, where it differs from ArduPlane's:
Navigator's waypoint acceptance, NPFG path following, the altitude first-order hold and
TECS's altitude reference, the end of the mission. Written from PX4 v1.15's sources and
parameter definitions (navigator mission_block / navigator_main, FixedwingPositionControl,
lib/npfg, lib/tecs, fw_path_navigation_params.c, navigator_params.c), not from its code.

- Acceptance (fixed-wing): within max(NAV_ACC_RAD, the position controller's published
  acceptance radius: NPFG's switch distance, min(500, NPFG_SW_DST_MLT x track error bound))
  or past the waypoint's finish line, and within NAV_FW_ALT_RAD in altitude. The item's
  own acceptance radius (param2) is used for multicopters only. Laterally within the
  switch distance but more than NAV_FW_ALT_RAD off in altitude, the position controller
  loiters round the waypoint (NAV_LOITER_RAD) until the altitude is reached, and leaves
  when its course points at the next waypoint (MIS_YAW_ERR).
- Between waypoints NPFG follows the line from the previous one (direct to the first
  after the take-off); the altitude setpoint is the first-order hold, sloped from the
  previous waypoint's altitude to reach the next one's at max(switch distance,
  NAV_LOITER_RAD) before it; TECS's reference model limits its rate to FW_T_CLMB_R_SP /
  FW_T_SINK_R_SP and its acceleration to FW_T_VERT_ACC; the height error is corrected at
  1/FW_T_ALT_TC with FW_T_HRATE_FF of the reference rate fed forward.
- NAV_LOITER_TO_ALT followed by waypoints (a climb in a loiter): the altitude held until
  within NAV_ACC_RAD + the radius of the centre, then the item's (TECS's reference at
  FW_T_CLMB_R_SP); reached within NAV_FW_ALT_RAD of it; with param1 (heading required) and
  the next waypoint beyond 1.2 radii, left once the course is within MIS_YAW_ERR of the
  bearing to it; with param4 (xtrack) the next leg starts at the circle's tangent point
  towards it (firmware.px4.loiter_exit_margin_deg; mission_block.cpp).
- The end: a loiter item at its radius (param3, else NAV_LOITER_RAD; its sign the
  direction, + clockwise), flown as commanded (no altitude scaling); a mission that ends at
  a waypoint is not followed by a return: PX4 loiters where the mission finished, at
  NAV_LOITER_RAD; an RTL climbs to RTL_RETURN_ALT (if below), flies straight home and
  circles there at NAV_LOITER_RAD, down to RTL_DESCEND_ALT.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from flightsim.autopilot import (
    NavCommand,
    NavMode,
    Period,
    _cross,
    _wrap_pi,
)
from mission_planner.firmware import px4
from mission_planner.firmware.px4 import DEFAULTS as PX4_DEFAULTS
from mission_planner.mission.model import Mission
from mission_planner.mission.params import mission_needs, needs_as_values
from mission_planner.world.scenario import Scenario

# NPFG's bound on the published switch distance (FixedwingPositionControl passes 500 m).
SWITCH_DISTANCE_CAP_M = 500.0
# Wings held within this bank below TAKEOFF_LEVEL_HEIGHT_M on the climb-out (as in the
# ArduPlane model; PX4's runway take-off limits roll near the ground too).
LEVEL_ROLL_LIMIT_DEG = 5.0
# The feed-forward's circle is never taken tighter than this (NPFG's MIN_RADIUS).
MIN_RADIUS_M = 0.5
# PX4 follows the bearing to a take-off item any distance off the launch point at all; one
# within this is taken as on it (there the bearing would be the rounding's, unpredictable).
TAKEOFF_ITEM_ON_LAUNCH_M = 1.0
# On the circle, for the measured turns: the course within 45 degrees of the tangent.
ON_CIRCLE_COS = math.cos(math.radians(45.0))


@dataclass(frozen=True, kw_only=True)
class Px4Params:
    """The PX4 parameters the flight is flown with: PX4's defaults (its profile's,
    mission_planner.firmware.px4.DEFAULTS) with mission.param's
    values over them."""

    acceptance_radius_m: float  # NAV_ACC_RAD
    altitude_acceptance_m: float  # NAV_FW_ALT_RAD
    loiter_radius_m: float  # NAV_LOITER_RAD (its sign the direction)
    yaw_error_deg: float  # MIS_YAW_ERR: the exit course of a loiter for altitude
    npfg_period_s: float
    npfg_damping: float
    npfg_period_lower_bound: bool
    npfg_period_upper_bound: bool
    npfg_roll_time_const_s: float
    npfg_switch_distance_multiplier: float
    npfg_period_safety_factor: float
    roll_limit_deg: float  # FW_R_LIM
    level_roll_limit_deg: float
    pitch_max_deg: float  # FW_P_LIM_MAX
    tecs_time_const_s: float  # FW_T_ALT_TC
    tecs_climb_max_m_s: float  # FW_T_CLMB_MAX
    tecs_sink_max_m_s: float  # FW_T_SINK_MAX
    climb_rate_target_m_s: float  # FW_T_CLMB_R_SP
    sink_rate_target_m_s: float  # FW_T_SINK_R_SP
    vertical_accel_m_s2: float  # FW_T_VERT_ACC
    height_rate_ff: float  # FW_T_HRATE_FF
    takeoff_pitch_min_deg: float  # FW_TKO_PITCH_MIN
    takeoff_airspeed_m_s: float  # FW_TKO_AIRSPD, else FW_AIRSPD_MIN
    rtl_return_alt_m: float
    rtl_descend_alt_m: float
    rotate_speed_m_s: float = 0.0  # the airframe's (RWTO_ROT_AIRSPD is not modelled)

    @classmethod
    def of(cls, values: Mapping[str, float]) -> Px4Params:
        v = dict(PX4_DEFAULTS)
        v.update(values)
        takeoff_speed = v["FW_TKO_AIRSPD"] if v["FW_TKO_AIRSPD"] > 0 else v["FW_AIRSPD_MIN"]
        return cls(
            acceptance_radius_m=v["NAV_ACC_RAD"],
            altitude_acceptance_m=v["NAV_FW_ALT_RAD"],
            loiter_radius_m=v["NAV_LOITER_RAD"],
            yaw_error_deg=v["MIS_YAW_ERR"],
            npfg_period_s=v["NPFG_PERIOD"],
            npfg_damping=v["NPFG_DAMPING"],
            npfg_period_lower_bound=bool(v["NPFG_LB_PERIOD"]),
            npfg_period_upper_bound=bool(v["NPFG_UB_PERIOD"]),
            npfg_roll_time_const_s=v["NPFG_ROLL_TC"],
            npfg_switch_distance_multiplier=v["NPFG_SW_DST_MLT"],
            npfg_period_safety_factor=v["NPFG_PERIOD_SF"],
            roll_limit_deg=v["FW_R_LIM"],
            level_roll_limit_deg=LEVEL_ROLL_LIMIT_DEG,
            pitch_max_deg=v["FW_P_LIM_MAX"],
            tecs_time_const_s=v["FW_T_ALT_TC"],
            tecs_climb_max_m_s=v["FW_T_CLMB_MAX"],
            tecs_sink_max_m_s=v["FW_T_SINK_MAX"],
            climb_rate_target_m_s=v["FW_T_CLMB_R_SP"],
            sink_rate_target_m_s=v["FW_T_SINK_R_SP"],
            vertical_accel_m_s2=v["FW_T_VERT_ACC"],
            height_rate_ff=v["FW_T_HRATE_FF"],
            takeoff_pitch_min_deg=v["FW_TKO_PITCH_MIN"],
            takeoff_airspeed_m_s=takeoff_speed,
            rtl_return_alt_m=v["RTL_RETURN_ALT"],
            rtl_descend_alt_m=v["RTL_DESCEND_ALT"],
        )

    @classmethod
    def for_mission(
        cls, mission: Mission, scenario: Scenario, overrides: Mapping[str, float] | None = None
    ) -> Px4Params:
        """The vehicle as mission.param asks it to be set (for a PX4 export: FW_AIRSPD_*,
        FW_R_LIM, RTL_RETURN_ALT), with `overrides` over that."""
        values = needs_as_values(mission_needs(mission, scenario))
        values.update(overrides or {})
        return cls.of(values)


# -- NPFG ------------------------------------------------------------------------------


def track_error_bound(ground_speed_m_s: float, time_const_s: float) -> float:
    """NPFG's track error boundary: ground speed x time constant (above 1 m/s; below, a
    smooth floor so the normalisation never divides by zero)."""
    if ground_speed_m_s > 1.0:
        return ground_speed_m_s * time_const_s
    return 0.5 * time_const_s * (ground_speed_m_s * ground_speed_m_s + 1.0)


def period_lower_bound(params: Px4Params) -> float:
    """The least stable period for the roll response (zero curvature, calm air), with
    NPFG_PERIOD_SF; 0 when bounding is off."""
    p = params
    if not p.npfg_period_lower_bound or p.npfg_roll_time_const_s <= 0.0:
        return 0.0
    if p.npfg_damping < 0.5:
        bound = math.pi * p.npfg_roll_time_const_s / p.npfg_damping
    else:
        bound = 4.0 * math.pi * p.npfg_roll_time_const_s * p.npfg_damping
    return bound * p.npfg_period_safety_factor


def adapted_period(params: Px4Params, air_turn_rate_rad_s: float = 0.0) -> float:
    """NPFG_PERIOD, no shorter than the lower bound, and on a curved path no longer than
    the period that would be critically damped there (NPFG_UB_PERIOD)."""
    p = params
    period = max(p.npfg_period_s, period_lower_bound(p))
    if p.npfg_period_lower_bound and p.npfg_period_upper_bound and air_turn_rate_rad_s > 1e-6:
        upper = 4.0 * math.pi * p.npfg_damping / air_turn_rate_rad_s
        if period > upper:
            period = max(period_lower_bound(p), upper)
    return period


def switch_distance(
    params: Px4Params, ground_speed_m_s: float, period_s: float | None = None
) -> float:
    """The distance NPFG switches at (the acceptance radius the position controller
    publishes): min(500 m, NPFG_SW_DST_MLT x track error bound)."""
    period = adapted_period(params) if period_s is None else period_s
    bound = track_error_bound(ground_speed_m_s, period * params.npfg_damping)
    return min(SWITCH_DISTANCE_CAP_M, params.npfg_switch_distance_multiplier * bound)


def acceptance_radius(params: Px4Params, switch_distance_m: float) -> float:
    """Navigator's acceptance (`firmware.px4.acceptance_m`) under `params`."""
    return px4.acceptance_m(params.acceptance_radius_m, switch_distance_m)


def first_order_hold_altitude(
    prev_z_m: float, target_z_m: float, leg_m: float, closest_m: float, accept_m: float
) -> float:
    """The altitude setpoint on a leg of `leg_m`: the previous waypoint's altitude moved
    linearly towards the target's so that it is reached `accept_m` before the target,
    by the closest distance to it flown so far (so it never goes back)."""
    if leg_m <= accept_m or closest_m <= accept_m:
        return target_z_m
    closest = min(closest_m, leg_m)
    return prev_z_m + (target_z_m - prev_z_m) * (leg_m - closest) / (leg_m - accept_m)


@dataclass
class Npfg:
    """NPFG (nonlinear path following guidance) on a line or circle, north-east axes
    (x north, y east) as ArduPilot's and PX4's; lateral acceleration positive to the right.
    The bearing to fly blends from straight at the path (at the track error bound) to
    along it (on the path); the air velocity that makes good that bearing in the wind is
    steered to with gain 4 pi damping / period; a circle adds its curvature feed-forward,
    ramped in near the path."""

    params: Px4Params
    period_s: float = 0.0
    track_error_bound_m: float = 0.0
    crosstrack_m: float = 0.0
    on_circle: bool = False

    def guide(
        self,
        tangent: tuple[float, float],
        track_error_m: float,
        curvature: float,
        vel: tuple[float, float],
        wind: tuple[float, float],
    ) -> float:
        """`tangent` the path's unit direction at the closest point, `track_error_m`
        positive right of the path, `curvature` positive for a clockwise path."""
        p = self.params
        air = (vel[0] - wind[0], vel[1] - wind[1])
        airspeed = max(math.hypot(*air), 1.0)
        ground_speed = math.hypot(*vel)
        self.period_s = period = adapted_period(p, abs(curvature) * airspeed)
        self.track_error_bound_m = bound = track_error_bound(ground_speed, period * p.npfg_damping)
        self.crosstrack_m = track_error_m
        normalized = min(abs(track_error_m) / bound, 1.0)
        look_ahead = 0.5 * math.pi * (normalized - 1.0) ** 2
        # Towards the path: against the side the aircraft is on.
        normal = (-tangent[1], tangent[0])  # 90 degrees right of the tangent
        side = 1.0 if track_error_m >= 0.0 else -1.0
        bearing = (
            -side * normal[0] * math.cos(look_ahead) + tangent[0] * math.sin(look_ahead),
            -side * normal[1] * math.cos(look_ahead) + tangent[1] * math.sin(look_ahead),
        )
        # The air velocity whose sum with the wind lies along the bearing.
        wind_across = _cross(wind[0], wind[1], bearing[0], bearing[1])
        across = max(-airspeed, min(airspeed, wind_across))
        along = math.sqrt(max(airspeed * airspeed - across * across, 0.0))
        right = (-bearing[1], bearing[0])
        ref = (along * bearing[0] + across * right[0], along * bearing[1] + across * right[1])
        gain = 4.0 * math.pi * p.npfg_damping / period
        cross = _cross(air[0], air[1], ref[0], ref[1])
        if air[0] * ref[0] + air[1] * ref[1] < 0.0:
            accel = gain * (airspeed if cross >= 0.0 else -airspeed)  # held beyond 90 degrees
        else:
            accel = gain * cross / airspeed
        if curvature != 0.0:
            # The curvature of the concentric circle the aircraft is on.
            frame_curvature = curvature / max(
                1.0 - curvature * track_error_m, abs(curvature) * MIN_RADIUS_M
            )
            tangent_speed = max(vel[0] * tangent[0] + vel[1] * tangent[1], 0.0)
            wind_along = wind[0] * tangent[0] + wind[1] * tangent[1]
            wind_cross = _cross(wind[0], wind[1], tangent[0], tangent[1])
            air_along = math.sqrt(max(airspeed * airspeed - wind_cross * wind_cross, 1e-6))
            speed_ratio = 1.0 + wind_along / air_along
            proximity = math.sin(look_ahead) ** 2
            accel += proximity * airspeed * speed_ratio * frame_curvature * tangent_speed
        return accel

    def waypoints(
        self,
        a: tuple[float, float],
        b: tuple[float, float],
        pos: tuple[float, float],
        vel: tuple[float, float],
        wind: tuple[float, float],
    ) -> float:
        """Along the line a -> b; before a (farther than the switch distance) straight to
        a, past b straight to b, as NPFG's waypoint mode."""
        self.on_circle = False
        abx, aby = b[0] - a[0], b[1] - a[1]
        ab = math.hypot(abx, aby)
        to_b = (b[0] - pos[0], b[1] - pos[1])
        from_a = (pos[0] - a[0], pos[1] - a[1])
        if ab < 1e-6:
            return self._direct(to_b, vel, wind)
        tangent = (abx / ab, aby / ab)
        if tangent[0] * from_a[0] + tangent[1] * from_a[1] < 0.0:
            ground_speed = math.hypot(*vel)
            if math.hypot(*from_a) > switch_distance(
                self.params, ground_speed, self.period_s or None
            ):
                return self._direct((-from_a[0], -from_a[1]), vel, wind)
        elif tangent[0] * -to_b[0] + tangent[1] * -to_b[1] > 0.0:
            return self._direct(to_b, vel, wind)
        return self.guide(
            tangent, _cross(tangent[0], tangent[1], from_a[0], from_a[1]), 0.0, vel, wind
        )

    def _direct(
        self, towards: tuple[float, float], vel: tuple[float, float], wind: tuple[float, float]
    ) -> float:
        distance = math.hypot(*towards)
        if distance < 1e-6:
            speed = max(math.hypot(*vel), 1e-6)
            return self.guide((vel[0] / speed, vel[1] / speed), 0.0, 0.0, vel, wind)
        return self.guide((towards[0] / distance, towards[1] / distance), 0.0, 0.0, vel, wind)

    def line(
        self,
        origin: tuple[float, float],
        bearing_rad: float,
        pos: tuple[float, float],
        vel: tuple[float, float],
        wind: tuple[float, float],
    ) -> float:
        """Along the line through `origin` on `bearing_rad` (the climb-out's)."""
        self.on_circle = False
        tangent = (math.cos(bearing_rad), math.sin(bearing_rad))
        offset = (pos[0] - origin[0], pos[1] - origin[1])
        return self.guide(
            tangent, _cross(tangent[0], tangent[1], offset[0], offset[1]), 0.0, vel, wind
        )

    def loiter(
        self,
        centre: tuple[float, float],
        radius_m: float,
        clockwise: bool,
        pos: tuple[float, float],
        vel: tuple[float, float],
        wind: tuple[float, float],
    ) -> float:
        direction = 1.0 if clockwise else -1.0
        dx, dy = pos[0] - centre[0], pos[1] - centre[1]
        distance = math.hypot(dx, dy)
        if distance > 0.1:
            ux, uy = dx / distance, dy / distance
        else:
            speed = max(math.hypot(*vel), 1e-6)
            ux, uy = vel[0] / speed, vel[1] / speed
        tangent = (-direction * uy, direction * ux)
        track_error = -direction * (distance - radius_m)
        accel = self.guide(tangent, track_error, direction / radius_m, vel, wind)
        # Circling: inside the track error bound, the course along the circle. (A circle
        # tighter than the roll limit allows is flown wider, and still counted.)
        speed = max(math.hypot(*vel), 1e-6)
        along = (vel[0] * tangent[0] + vel[1] * tangent[1]) / speed
        self.on_circle = abs(track_error) < self.track_error_bound_m and along > ON_CIRCLE_COS
        return accel


# -- TECS's altitude reference ---------------------------------------------------------


@dataclass
class Px4HeightDemand:
    """TECS's altitude reference model: the setpoint followed at no more than
    FW_T_CLMB_R_SP up and FW_T_SINK_R_SP down, its rate changing no faster than
    FW_T_VERT_ACC (PX4 also limits the jerk: not modelled); FW_T_HRATE_FF of its rate is
    the climb feed-forward."""

    params: Px4Params
    altitude_m: float | None = None
    rate_m_s: float = 0.0

    def reset(self, height_m: float) -> None:
        self.altitude_m = height_m
        self.rate_m_s = 0.0

    def update(self, demand_m: float, dt: float) -> tuple[float, float]:
        p = self.params
        if self.altitude_m is None:
            self.reset(demand_m)
        assert self.altitude_m is not None
        error = demand_m - self.altitude_m
        accel = max(p.vertical_accel_m_s2, 1e-3)
        # The fastest rate from which the reference can still stop at the setpoint.
        wanted = math.copysign(math.sqrt(2.0 * accel * abs(error)), error)
        wanted = max(-p.sink_rate_target_m_s, min(p.climb_rate_target_m_s, wanted))
        step = max(-accel * dt, min(accel * dt, wanted - self.rate_m_s))
        self.rate_m_s += step
        if abs(error) <= abs(self.rate_m_s) * dt and abs(self.rate_m_s) <= accel * dt:
            self.altitude_m, self.rate_m_s = demand_m, 0.0
        else:
            self.altitude_m += self.rate_m_s * dt
        return self.altitude_m, p.height_rate_ff * self.rate_m_s


# -- the mission -----------------------------------------------------------------------


@dataclass
class Px4Mode(NavMode[Px4Params]):
    """The mission's navigation commands as PX4's Navigator and fixed-wing position
    controller run them; the sequence and phases are NavMode's."""

    npfg: Npfg = field(init=False)
    launch_ne: tuple[float, float] | None = None  # where the climb-out's line starts
    takeoff_bearing_rad: float | None = None  # towards the take-off item (None: launch heading)
    closest_m: float = math.inf  # the closest the current waypoint has been (the FOH)
    altitude_loiter: bool = False  # circling the waypoint for its altitude
    returns: bool = False  # the mission ends with NAV_RETURN_TO_LAUNCH
    _climb_hold_m: float | None = None  # a NAV_LOITER_TO_ALT's altitude before the circle

    def __post_init__(self) -> None:
        super().__post_init__()
        self.npfg = Npfg(self.params)
        self.height = Px4HeightDemand(self.params)

    def _switch_distance(self, vel: tuple[float, float]) -> float:
        return switch_distance(self.params, math.hypot(*vel), self.npfg.period_s or None)

    def _steer_waypoint(
        self,
        a: tuple[float, float],
        b: tuple[float, float],
        pos: tuple[float, float],
        vel: tuple[float, float],
        yaw: float,
        dt: float,
    ) -> float:
        return self.npfg.waypoints(a, b, pos, vel, self.wind_ne)

    def _steer_loiter(
        self,
        centre: tuple[float, float],
        radius_m: float,
        clockwise: bool,
        pos: tuple[float, float],
        vel: tuple[float, float],
        yaw: float,
    ) -> float:
        return self.npfg.loiter(centre, radius_m, clockwise, pos, vel, self.wind_ne)

    def _steer_takeoff(
        self, pos: tuple[float, float], vel: tuple[float, float], yaw: float, speed: float
    ) -> float:
        # The line from where the take-off began towards the take-off item (a PX4 export
        # puts it where the planned climb ends), or along the launch heading when the item
        # stands on the launch point (FixedWingModeManager, control_auto_takeoff).
        if self.launch_ne is None:
            self.launch_ne = pos
            target = self.current
            if target is not None and target.kind == "takeoff":
                dn, de = target.y_m - pos[0], target.x_m - pos[1]
                if math.hypot(dn, de) > TAKEOFF_ITEM_ON_LAUNCH_M:
                    self.takeoff_bearing_rad = math.atan2(de, dn)
        if speed < 1.0:
            return 0.0
        bearing = self.takeoff_bearing_rad
        if bearing is None:
            bearing = self.runway_heading_rad
        # PX4 follows that line, but its SITL airplane held its climb up to 21 m off it
        # (NPFG has no integrator against the airframe's own drift; docs/flightsim.md, "PX4
        # against its firmware"): the prediction flies the line turned by the course error
        # the climb-out check covers, so its take-off figures are not below the firmware's.
        bearing += self.course_error_rad
        return self.npfg.line(self.launch_ne, bearing, pos, vel, self.wind_ne)

    def _on_circle(self) -> bool:
        return self.npfg.on_circle

    def _takeoff_min_pitch_rad(self, target: NavCommand) -> float:
        return math.radians(self.params.takeoff_pitch_min_deg)

    def _speed_eas(self, takeoff: bool) -> float | None:
        # The climb-out at FW_TKO_AIRSPD (else FW_AIRSPD_MIN), never above the cruise.
        return min(self.params.takeoff_airspeed_m_s, self.cruise_eas_m_s) if takeoff else None

    def _advance(self, position: tuple[float, float, float]) -> None:
        self.closest_m = math.inf
        self.altitude_loiter = False
        super()._advance(position)

    def _fly_waypoint(
        self,
        target: NavCommand,
        here: tuple[float, float, float],
        vel: tuple[float, float],
        yaw: float,
        eas2tas: float,
        dt: float,
        reached: list[int],
    ) -> tuple[float, float]:
        p = self.params
        x, y, z = here
        pos_ne = (y, x)
        distance = math.hypot(target.x_m - x, target.y_m - y)
        switch = self._switch_distance(vel)
        accept = acceptance_radius(p, switch)
        altitude_off = abs(z - target.z_m) > p.altitude_acceptance_m
        # Close laterally but not at its altitude: circle the waypoint until it is.
        if altitude_off and (distance < switch or self.altitude_loiter):
            self.altitude_loiter = True
        if self.altitude_loiter:
            radius = abs(p.loiter_radius_m)
            lat_acc = self.npfg.loiter(
                (target.y_m, target.x_m), radius, p.loiter_radius_m >= 0, pos_ne, vel, self.wind_ne
            )
            if not altitude_off and self._exit_course_reached(target, here, vel, radius):
                self._reach_waypoint(target, here, reached)
            return lat_acc, target.z_m
        a = (self.prev[1], self.prev[0]) if self.crosstrack else pos_ne
        lat_acc = self.npfg.waypoints(a, (target.y_m, target.x_m), pos_ne, vel, self.wind_ne)
        height_dem = self._height_along(target, x, y)
        ax, ay = target.x_m - self.prev[0], target.y_m - self.prev[1]
        past = (
            self.crosstrack
            and ax * ax + ay * ay > 1e-6
            and (x - target.x_m) * ax + (y - target.y_m) * ay > 0.0
        )
        if (distance <= accept or past) and not altitude_off:
            self._reach_waypoint(target, here, reached)
        return lat_acc, height_dem

    def _exit_course_reached(
        self,
        target: NavCommand,
        here: tuple[float, float, float],
        vel: tuple[float, float],
        radius_m: float,
    ) -> bool:
        """Leaving a loiter for altitude: the course within MIS_YAW_ERR of the bearing to
        the next position, if that is far enough away to point at."""
        following = next((c for c in self.commands[self.index + 1 :] if c.kind != "rtl"), None)
        if following is None:
            return True
        gap = math.hypot(following.x_m - target.x_m, following.y_m - target.y_m)
        if gap <= 1.2 * radius_m:
            return True
        bearing = math.atan2(following.x_m - here[0], following.y_m - here[1])
        course = math.atan2(vel[1], vel[0])
        return abs(_wrap_pi(bearing - course)) < math.radians(self.params.yaw_error_deg)

    def _height_along(self, target: NavCommand, x: float, y: float) -> float:
        if target.kind == "rtl":
            # Home at the return altitude; the descent once circling over it.
            near = math.hypot(target.x_m - x, target.y_m - y) <= abs(target.radius_m) + (
                self.npfg.track_error_bound_m * self.params.npfg_switch_distance_multiplier
            )
            return self.home_m[2] + self.params.rtl_descend_alt_m if near else target.z_m
        if not self.crosstrack:
            return target.z_m  # after the take-off: no hold from the take-off's altitude
        leg = math.hypot(target.x_m - self.prev[0], target.y_m - self.prev[1])
        self.closest_m = min(self.closest_m, math.hypot(target.x_m - x, target.y_m - y))
        accept = max(
            self.npfg.track_error_bound_m * self.params.npfg_switch_distance_multiplier,
            abs(target.radius_m) or abs(self.params.loiter_radius_m),
        )
        return first_order_hold_altitude(self.prev[2], target.z_m, leg, self.closest_m, accept)

    def _loiter_radius(self, target: NavCommand, eas2tas: float) -> float:
        return target.radius_m or abs(self.params.loiter_radius_m)

    def _climb_height(self, target: NavCommand, now: Period) -> float:
        x, y, z = now.here
        if not self._climb_locked:
            radius = self._loiter_radius(target, now.eas2tas)
            near = math.hypot(target.x_m - x, target.y_m - y) <= (
                self.params.acceptance_radius_m + radius
            )
            self._climb_locked = near
            if not near:
                if self._climb_hold_m is None:
                    self._climb_hold_m = z
                return self._climb_hold_m
        self._climb_hold_m = None
        return target.z_m

    def _climb_alt_tolerance_m(self) -> float:
        return self.params.altitude_acceptance_m

    def _climb_exit_margin_deg(self, gap_m: float, radius_m: float) -> float:
        return px4.loiter_exit_margin_deg(gap_m, radius_m, self.params.yaw_error_deg)

    def _climb_exit_start(
        self, done: NavCommand, position: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        # The tangent point of the item's circle towards the next waypoint.
        following = next((c for c in self.commands[self.index + 1 :] if c.kind != "rtl"), None)
        if following is None:
            return position
        radius = abs(done.radius_m) or abs(self.params.loiter_radius_m)
        dx, dy = following.x_m - done.x_m, following.y_m - done.y_m
        distance = math.hypot(dx, dy)
        inner = math.acos(min(radius / max(distance, 1e-6), 1.0))
        bearing = math.atan2(dx, dy)  # compass
        bearing += -inner if done.clockwise else inner
        return (
            done.x_m + radius * math.sin(bearing),
            done.y_m + radius * math.cos(bearing),
            done.z_m,
        )

    def _mission_complete(self, position: tuple[float, float, float]) -> None:
        if self.returns:
            self.start_rtl(position)
            return
        # "Mission finished, loitering": round where the aircraft is, at NAV_LOITER_RAD.
        target = NavCommand(
            kind="loiter",
            seq=-1,
            x_m=position[0],
            y_m=position[1],
            z_m=position[2],
            radius_m=abs(self.params.loiter_radius_m),
            clockwise=self.params.loiter_radius_m >= 0,
        )
        self._begin_ending(target, "loiter", position)

    def start_rtl(self, position: tuple[float, float, float]) -> None:
        """Return: at RTL_RETURN_ALT above home (or higher, if already), straight home,
        circling there at NAV_LOITER_RAD down to RTL_DESCEND_ALT."""
        p = self.params
        altitude = max(position[2], self.home_m[2] + p.rtl_return_alt_m)
        target = NavCommand(
            kind="rtl",
            seq=-1,
            x_m=self.home_m[0],
            y_m=self.home_m[1],
            z_m=altitude,
            radius_m=abs(p.loiter_radius_m),
            clockwise=p.loiter_radius_m >= 0,
        )
        self._begin_ending(target, "rtl", position)
