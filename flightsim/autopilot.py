"""ArduPlane's AUTO mode as the flight's autopilot: the mission's navigation commands
sequenced as the firmware sequences them, steered by its L1 laws, with TECS's height-demand
shaping. Written from the firmware's documented and observable behaviour (ArduPlane
4.5-4.7: commands_logic, AP_L1_Control, AP_TECS), not from its code.

- NAV_TAKEOFF: the runway heading held (heading-hold L1) at full throttle, the item's pitch
  as the minimum once rotated, until the take-off height above home; then "takeoff
  complete": the next waypoint is flown to DIRECTLY from where the aircraft is. The course
  held is locked during the roll, 2 s after the ground speed passes 5 m/s ("Holding
  course"), from the GPS course then, which the firmware measured off the runway by up to
  takeoff.COURSE_ERROR_DEG: the flight holds the runway heading plus `course_error_rad`
  from that moment (through the air where the airframe's own sideslip would reduce it),
  as a heading: in a crosswind the climb drifts downwind (mission_planner.path.wind).
- NAV_WAYPOINT: L1 along the line from the previous waypoint; the waypoint is reached
  within its acceptance radius (the item's own, else turn_distance(WP_RADIUS): the radius
  scaled by (TAS/EAS)^2, capped at the L1 distance, shrunk for turns under 90 degrees) or
  on passing its finish line (the perpendicular to the leg through it).
- The height demanded along a leg is the previous waypoint's altitude moved towards the
  next one in proportion to the along-track distance flown (at once when they differ by
  less than ALT_SLOPE_MIN), then rate-limited to
  TECS_CLMB_MAX / TECS_SINK_MAX and lagged by TECS_HDEM_TCONST before the energy loops
  correct it with TECS_TIME_CONST: that is why the firmware trails every climb.
- NAV_LOITER_TO_ALT followed by waypoints (a climb in a loiter): L1 loiter round the item at
  the radius it flies (loiter_radius, as below); the item's altitude demanded once on the
  circle (before, sloped from where the command began), so TECS climbs at TECS_CLMB_MAX;
  the altitude counts as reached within 5 m, on the circle; then the item ends once the
  ground course is within 10 deg of the bearing to the next waypoint (20 deg when that is
  within 1.05 radii, at once within 0.99 radii; 10 deg more per circle flown since the
  altitude was reached), and the next leg runs from there (param4, xtrack)
  (firmware.ardupilot.loiter_exit_margin_deg).
- Final loiter (or RTL, or the end of the mission, which ArduPlane turns into an RTL):
  L1 loiter capture and circle at the radius the firmware flies (loiter_radius: with
  NAVL1_LIM_BANK the larger of the item's radius and V_EAS^2/(g tan bank) (TAS/EAS)^2,
  without it the radius scaled by (TAS/EAS)^2).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Generic, Literal, NamedTuple, Protocol, TypeVar

from mission_planner.firmware import ardupilot
from mission_planner.mission.model import Mission
from mission_planner.mission.params import mission_needs, needs_as_values
from mission_planner.world.scenario import Scenario

G = 9.80665
PHASES = ("takeoff", "transit", "legs", "ending")
NavKind = Literal["takeoff", "waypoint", "loiter", "loiter_to_alt", "rtl", "land"]
# ArduPlane aims at waypoint B once it is 3 s of ground speed past it.
PAST_B_S = 3.0
# Below this height above home on take-off the bank is held to LEVEL_ROLL_LIMIT.
TAKEOFF_LEVEL_HEIGHT_M = 10.0
# A loiter is flown half a turn to settle on its circle before its turns are measured.
SETTLE_TURNS = 0.5
# ArduPlane locks its take-off course this long after the ground speed passes the speed.
COURSE_LOCK_SPEED_M_S = 5.0
COURSE_LOCK_DELAY_S = 2.0


def _wrap_pi(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _cross(ax: float, ay: float, bx: float, by: float) -> float:
    """ArduPilot's Vector2f % in north-east axes (x north, y east)."""
    return ax * by - ay * bx


@dataclass(frozen=True, kw_only=True)
class AutopilotParams:
    """The parameters the flight is flown with: ArduPlane's defaults (the SITL table,
    flightsim.sitl.params) with mission.param's values over them."""

    l1_period_s: float
    l1_damping: float
    l1_xtrack_i: float
    wp_radius_m: float
    loiter_radius_m: float  # WP_LOITER_RAD
    rtl_radius_m: float
    rtl_altitude_m: float  # above home; -1 keeps the current altitude
    roll_limit_deg: float
    level_roll_limit_deg: float
    loiter_bank_deg: float  # NAVL1_LIM_BANK
    tecs_time_const_s: float
    tecs_climb_max_m_s: float
    tecs_sink_max_m_s: float
    tecs_hdem_tconst_s: float
    pitch_max_deg: float
    rotate_speed_m_s: float  # TKOFF_ROTATE_SPD (0: the airframe's rotation speed)
    alt_slope_min_m: float  # ALT_SLOPE_MIN: smaller height changes are not sloped

    @classmethod
    def of(cls, values: Mapping[str, float]) -> AutopilotParams:
        v = dict(ardupilot.DEFAULTS)
        v.update(values)
        return cls(
            l1_period_s=v["NAVL1_PERIOD"],
            l1_damping=v["NAVL1_DAMPING"],
            l1_xtrack_i=v["NAVL1_XTRACK_I"],
            wp_radius_m=v["WP_RADIUS"],
            loiter_radius_m=v["WP_LOITER_RAD"],
            rtl_radius_m=v["RTL_RADIUS"],
            rtl_altitude_m=v["RTL_ALTITUDE"],
            roll_limit_deg=v["ROLL_LIMIT_DEG"],
            level_roll_limit_deg=v["LEVEL_ROLL_LIMIT"],
            loiter_bank_deg=v["NAVL1_LIM_BANK"],
            tecs_time_const_s=v["TECS_TIME_CONST"],
            tecs_climb_max_m_s=v["TECS_CLMB_MAX"],
            tecs_sink_max_m_s=v["TECS_SINK_MAX"],
            tecs_hdem_tconst_s=v["TECS_HDEM_TCONST"],
            pitch_max_deg=v["TECS_PITCH_MAX"],
            rotate_speed_m_s=v["TKOFF_ROTATE_SPD"],
            alt_slope_min_m=v["ALT_SLOPE_MIN"],
        )

    @classmethod
    def for_mission(
        cls, mission: Mission, scenario: Scenario, overrides: Mapping[str, float] | None = None
    ) -> AutopilotParams:
        """The vehicle as mission.param asks it to be set (what `uavplan upload
        --apply-params` sets), with `overrides` (a vehicle's own values) over that."""
        values = needs_as_values(mission_needs(mission, scenario))
        values.update(overrides or {})
        return cls.of(values)


@dataclass(frozen=True, kw_only=True)
class NavCommand:
    """One navigation item as the autopilot runs it (local metres, altitude AMSL)."""

    kind: NavKind
    seq: int
    x_m: float
    y_m: float
    z_m: float
    accept_m: float = 0.0  # a waypoint's own acceptance radius (0: turn_distance)
    radius_m: float = 0.0  # a loiter's radius as the item gives it (0: WP_LOITER_RAD)
    clockwise: bool = True
    turns: float | None = None  # None: unlimited (the flight stops after one circle)
    pitch_deg: float = 0.0  # NAV_TAKEOFF's minimum pitch


def l1_distance(params: AutopilotParams, ground_speed_m_s: float) -> float:
    return params.l1_damping * params.l1_period_s * ground_speed_m_s / math.pi


def turn_distance(
    params: AutopilotParams, eas2tas: float, ground_speed_m_s: float, turn_angle_deg: float
) -> float:
    """ArduPlane's default acceptance distance (`ardupilot.turn_distance_m`) for `params`."""
    return ardupilot.turn_distance_m(
        params.wp_radius_m,
        eas2tas=eas2tas,
        l1_distance_m=l1_distance(params, ground_speed_m_s),
        turn_angle_deg=turn_angle_deg,
    )


def loiter_radius(
    params: AutopilotParams, radius_m: float, eas2tas: float, airspeed_eas_m_s: float
) -> float:
    """The radius ArduPlane flies for a loiter of `radius_m` at this altitude and speed
    (`mission_planner.firmware.ardupilot.commanded_loiter_radius_m`, which the checks use)."""
    return ardupilot.commanded_loiter_radius_m(
        radius_m,
        eas2tas=eas2tas,
        airspeed_eas_m_s=airspeed_eas_m_s,
        loiter_bank_deg=params.loiter_bank_deg,
    )


@dataclass
class L1Controller:
    """AP_L1_Control's waypoint, loiter and heading-hold laws. Positions and velocities
    are north-east (x north, y east) here, as the firmware has them; lateral acceleration
    is positive to the right."""

    params: AutopilotParams
    xtrack_i: float = 0.0
    last_nu: float = 0.0
    l1_m: float = 0.0
    on_circle: bool = False
    crosstrack_m: float = 0.0

    def _indecision(self, nu: float, bearing_to_target: float, yaw: float) -> float:
        limit = 0.9 * math.pi
        if (
            abs(nu) > limit
            and abs(self.last_nu) > limit
            and abs(_wrap_pi(bearing_to_target - yaw)) > math.radians(120.0)
            and nu * self.last_nu < 0.0
        ):
            nu = self.last_nu
        self.last_nu = nu
        return nu

    def waypoint(
        self,
        a: tuple[float, float],
        b: tuple[float, float],
        pos: tuple[float, float],
        vel: tuple[float, float],
        yaw: float,
        dt: float,
    ) -> float:
        p = self.params
        k = 4.0 * p.l1_damping**2
        speed = math.hypot(*vel)
        if speed < 0.1 or abs(_wrap_pi(math.atan2(vel[1], vel[0]) - yaw)) >= 0.5 * math.pi:
            speed = 0.1
            vel = (speed * math.cos(yaw), speed * math.sin(yaw))
        self.l1_m = l1 = l1_distance(p, speed)
        abx, aby = b[0] - a[0], b[1] - a[1]
        ab_len = math.hypot(abx, aby)
        if ab_len < 1e-6:
            abx, aby = b[0] - pos[0], b[1] - pos[1]
            if math.hypot(abx, aby) < 1e-6:
                abx, aby = math.cos(yaw), math.sin(yaw)
        norm = math.hypot(abx, aby)
        ux, uy = abx / norm, aby / norm
        ax_, ay_ = pos[0] - a[0], pos[1] - a[1]
        self.crosstrack_m = xtrack = _cross(ax_, ay_, ux, uy)
        a_dist = math.hypot(ax_, ay_)
        along = ax_ * ux + ay_ * uy
        if a_dist > l1 and along / max(a_dist, 1.0) < -0.7071:
            tx, ty = -ax_ / a_dist, -ay_ / a_dist  # back to A
            nu = math.atan2(_cross(vel[0], vel[1], tx, ty), vel[0] * tx + vel[1] * ty)
        elif along > ab_len + speed * PAST_B_S:
            bx_, by_ = pos[0] - b[0], pos[1] - b[1]
            d = max(math.hypot(bx_, by_), 1e-6)
            tx, ty = -bx_ / d, -by_ / d
            nu = math.atan2(_cross(vel[0], vel[1], tx, ty), vel[0] * tx + vel[1] * ty)
        else:
            nu2 = math.atan2(_cross(vel[0], vel[1], ux, uy), vel[0] * ux + vel[1] * uy)
            nu1 = math.asin(max(-0.7071, min(0.7071, xtrack / max(l1, 0.1))))
            if p.l1_xtrack_i > 0 and abs(nu1) < math.radians(5.0):
                self.xtrack_i = max(-0.1, min(0.1, self.xtrack_i + nu1 * p.l1_xtrack_i * dt))
            nu = nu1 + self.xtrack_i + nu2
        nu = self._indecision(nu, math.atan2(b[1] - pos[1], b[0] - pos[0]), yaw)
        nu = max(-0.5 * math.pi, min(0.5 * math.pi, nu))
        self.on_circle = False
        return k * speed * speed / l1 * math.sin(nu)

    def loiter(
        self,
        centre: tuple[float, float],
        radius_m: float,
        clockwise: bool,
        pos: tuple[float, float],
        vel: tuple[float, float],
        yaw: float,
    ) -> float:
        """Capture (L1 towards the centre) and circle (PD on the radial error plus the
        centripetal term), switched where the two demands cross; `radius_m` as flown."""
        p = self.params
        direction = 1.0 if clockwise else -1.0
        omega = 2.0 * math.pi / p.l1_period_s
        kx, kv = omega * omega, 2.0 * p.l1_damping * omega
        k = 4.0 * p.l1_damping**2
        speed = max(math.hypot(*vel), 1.0)
        self.l1_m = l1 = l1_distance(p, speed)
        ax_, ay_ = pos[0] - centre[0], pos[1] - centre[1]
        dist = math.hypot(ax_, ay_)
        if dist > 0.1:
            ux, uy = ax_ / dist, ay_ / dist
        elif math.hypot(*vel) > 0.1:
            ux, uy = vel[0] / math.hypot(*vel), vel[1] / math.hypot(*vel)
        else:
            ux, uy = math.cos(yaw), math.sin(yaw)
        xtrack_vel_cap = _cross(ux, uy, vel[0], vel[1])
        ltrack_vel_cap = -(vel[0] * ux + vel[1] * uy)
        nu = math.atan2(xtrack_vel_cap, ltrack_vel_cap)
        nu = self._indecision(nu, math.atan2(-uy, -ux), yaw)
        nu = max(-0.5 * math.pi, min(0.5 * math.pi, nu))
        capture = k * speed * speed / l1 * math.sin(nu)
        radial_vel = -ltrack_vel_cap
        self.crosstrack_m = radial_err = dist - radius_m
        pd = radial_err * kx + radial_vel * kv
        tangent = xtrack_vel_cap * direction
        if ltrack_vel_cap < 0.0 and tangent < 0.0:
            pd = max(pd, 0.0)
        centripetal = tangent * tangent / max(0.5 * radius_m, radius_m + radial_err)
        circle = direction * (pd + centripetal)
        if radial_err > 0.0 and direction * capture < direction * circle:
            self.on_circle = False
            return capture
        self.on_circle = True
        return circle

    def heading_hold(self, heading: float, yaw: float, ground_speed_m_s: float) -> float:
        omega = 4.4428 / self.params.l1_period_s
        nu = max(-0.5 * math.pi, min(0.5 * math.pi, _wrap_pi(heading - yaw)))
        self.on_circle = False
        self.crosstrack_m = 0.0
        return 2.0 * math.sin(nu) * ground_speed_m_s * omega


@dataclass
class HeightDemand:
    """TECS's shaping of the height demand: a two-point average, the climb and sink rate
    limits, then a first-order lag (TECS_HDEM_TCONST); its rate is the climb feed-forward."""

    params: AutopilotParams
    previous_in: float | None = None
    rate_limited: float = 0.0
    filtered: float = 0.0
    rate_m_s: float = 0.0

    def reset(self, height_m: float) -> None:
        self.previous_in = height_m
        self.rate_limited = self.filtered = height_m
        self.rate_m_s = 0.0

    def update(self, demand_m: float, dt: float) -> tuple[float, float]:
        p = self.params
        if self.previous_in is None:
            self.reset(demand_m)
        assert self.previous_in is not None
        averaged = 0.5 * (demand_m + self.previous_in)
        self.previous_in = demand_m
        step = averaged - self.rate_limited
        step = max(-p.tecs_sink_max_m_s * dt, min(p.tecs_climb_max_m_s * dt, step))
        self.rate_limited += step
        tconst = max(p.tecs_hdem_tconst_s, dt)
        self.rate_m_s = (self.rate_limited - self.filtered) / tconst
        coef = min(dt / (dt + tconst), 1.0)
        self.filtered = self.rate_limited * coef + (1.0 - coef) * self.filtered
        return self.filtered, self.rate_m_s


class Period(NamedTuple):
    """What one control period's navigation reads of the aircraft: where it is (x east,
    y north, z AMSL), its ground velocity (north, east), yaw, TAS/EAS, the period. (A
    named tuple, as `AutoDemand`: made every period, where a frozen dataclass's
    construction costs three times as much.)"""

    here: tuple[float, float, float]
    vel_ne: tuple[float, float]
    yaw: float
    eas2tas: float
    dt: float


class AutoDemand(NamedTuple):
    """What AUTO asks of the inner loops this control period."""

    phase: str
    bank_rad: float
    height_m: float
    climb_feedforward_m_s: float
    takeoff: bool  # full throttle, pitch at least `min_pitch_rad`
    min_pitch_rad: float
    on_ground_steer: float | None  # heading error (rad) to steer on the runway
    reached: tuple[int, ...]  # mission seqs reached this period
    speed_eas_m_s: float | None = None  # an airspeed of its own (None: the cruise speed)


class ModeParams(Protocol):
    """What the flight and the sequencer read of a firmware's parameters, whichever it is
    (`AutopilotParams` for ArduPlane, `flightsim.px4.Px4Params` for PX4)."""

    @property
    def roll_limit_deg(self) -> float: ...
    @property
    def level_roll_limit_deg(self) -> float: ...
    @property
    def loiter_radius_m(self) -> float: ...
    @property
    def tecs_time_const_s(self) -> float: ...
    @property
    def tecs_climb_max_m_s(self) -> float: ...
    @property
    def tecs_sink_max_m_s(self) -> float: ...
    @property
    def pitch_max_deg(self) -> float: ...
    @property
    def rotate_speed_m_s(self) -> float: ...


class HeightShaping(Protocol):
    """A firmware's shaping of the height it demands: (height, climb feed-forward)."""

    def reset(self, height_m: float) -> None: ...
    def update(self, demand_m: float, dt: float) -> tuple[float, float]: ...


P = TypeVar("P", bound=ModeParams)


@dataclass
class NavMode(Generic[P]):
    """The mission's navigation commands run one after another: the sequence, the phases,
    the loiter's measured turns. What a firmware does differently (steering, acceptance,
    the height demanded, the end of the mission) is in the hooks a subclass fills in:
    `AutoMode` for ArduPlane, `flightsim.px4.Px4Mode` for PX4."""

    commands: tuple[NavCommand, ...]
    params: P
    home_m: tuple[float, float, float]
    runway_heading_rad: float
    cruise_eas_m_s: float
    height: HeightShaping = field(init=False)
    index: int = 0
    prev: tuple[float, float, float] = (0.0, 0.0, 0.0)  # x east, y north, z AMSL
    crosstrack: bool = True
    phase: str = "legs"
    done: bool = False
    loiter_swept_rad: float = 0.0
    _last_angle: float | None = None
    flown_radius_samples: list[float] = field(default_factory=list)  # once settled
    widest_m: float = 0.0  # the farthest from the centre since the ending began
    loiter_radius_m: float | None = None  # the radius being flown
    loiter_centre_m: tuple[float, float] | None = None
    ending_kind: str | None = None
    rtl_target: NavCommand | None = None
    mode_target: NavCommand | None = None  # a mode's circle (LOITER, RTL), not the mission
    first_waypoint: int | None = None
    last_waypoint: int | None = None
    wind_ne: tuple[float, float] = (0.0, 0.0)  # this period's wind, north-east m/s
    course_error_rad: float = 0.0  # the take-off course's error, once locked
    held_course_rad: float = field(init=False)  # the take-off course held now
    _course_lock_s: float = 0.0  # time above COURSE_LOCK_SPEED_M_S on the take-off
    climb_alt_reached: bool = False  # a NAV_LOITER_TO_ALT's altitude reached
    climb_swept_rad: float = 0.0  # flown round its circle since then
    _climb_last_angle: float | None = None
    _climb_locked: bool = False  # its altitude demanded
    climb_exits: list[tuple[float, float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.held_course_rad = self.runway_heading_rad
        waypoints = [i for i, c in enumerate(self.commands) if c.kind == "waypoint"]
        self.first_waypoint = waypoints[0] if waypoints else None
        # A descent in a loiter after the goal (a land ending's) is the ending's: the last
        # of the route's waypoints is the goal before it, not the approach after it.
        descents = [i for i, c in enumerate(self.commands) if c.kind == "loiter_to_alt"
                    and waypoints and i > waypoints[0]]  # fmt: skip
        route = [i for i in waypoints if not descents or i < descents[0]]
        self.last_waypoint = route[-1] if route else None
        first = self.commands[0] if self.commands else None
        self.phase = "takeoff" if first is not None and first.kind == "takeoff" else "legs"

    # -- what a firmware model fills in ------------------------------------------------

    def _steer_waypoint(
        self,
        a: tuple[float, float],
        b: tuple[float, float],
        pos: tuple[float, float],
        vel: tuple[float, float],
        yaw: float,
        dt: float,
    ) -> float:
        """Lateral acceleration (m/s^2, + right) along the line a -> b (north-east)."""
        raise NotImplementedError

    def _steer_loiter(
        self,
        centre: tuple[float, float],
        radius_m: float,
        clockwise: bool,
        pos: tuple[float, float],
        vel: tuple[float, float],
        yaw: float,
    ) -> float:
        raise NotImplementedError

    def _steer_takeoff(
        self, pos: tuple[float, float], vel: tuple[float, float], yaw: float, speed: float
    ) -> float:
        """The climb-out's steering: ArduPlane holds a course, PX4 follows a line."""
        raise NotImplementedError

    def _on_circle(self) -> bool:
        raise NotImplementedError

    def _lock_course(self, ground_speed: float, dt: float) -> None:
        """Where the firmware locks the take-off course it then holds (`held_course_rad`);
        by default it holds the runway heading throughout."""

    def _takeoff_min_pitch_rad(self, target: NavCommand) -> float:
        raise NotImplementedError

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
        """(lateral acceleration, height demand) towards a waypoint; `_reach_waypoint`
        once the firmware counts it reached."""
        raise NotImplementedError

    def _height_along(self, target: NavCommand, x: float, y: float) -> float:
        """The height demanded on the way to `target` (before the TECS shaping)."""
        raise NotImplementedError

    def _loiter_radius(self, target: NavCommand, eas2tas: float) -> float:
        """The radius the firmware flies for this loiter (or RTL circle)."""
        raise NotImplementedError

    def _mission_complete(self, position: tuple[float, float, float]) -> None:
        """What the firmware does when the last command is done."""
        raise NotImplementedError

    def _climb_height(self, target: NavCommand, now: Period) -> float:
        """The height demanded in a NAV_LOITER_TO_ALT (before the TECS shaping)."""
        raise NotImplementedError

    def _climb_alt_tolerance_m(self) -> float:
        """How near its altitude a NAV_LOITER_TO_ALT counts it reached."""
        raise NotImplementedError

    def _climb_exit_margin_deg(self, gap_m: float, radius_m: float) -> float:
        """How far off the bearing to the next waypoint the course may be to leave."""
        raise NotImplementedError

    def _climb_exit_start(
        self, done: NavCommand, position: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        """Where the leg after a NAV_LOITER_TO_ALT starts."""
        raise NotImplementedError

    # -- helpers -----------------------------------------------------------------------

    @property
    def current(self) -> NavCommand | None:
        """The command flown now: a mode's circle, the ending, or the mission's."""
        if self.mode_target is not None:
            return self.mode_target
        if self.rtl_target is not None:
            return self.rtl_target
        return self.commands[self.index] if self.index < len(self.commands) else None

    def _reach_waypoint(
        self, target: NavCommand, position: tuple[float, float, float], reached: list[int]
    ) -> None:
        reached.append(target.seq)
        if self.index == self.last_waypoint:
            self.phase = "ending"
        elif self.phase == "transit" or self.index == self.first_waypoint:
            self.phase = "legs"
        self._advance(position)

    def _advance(self, position: tuple[float, float, float]) -> None:
        done = self.commands[self.index]
        if done.kind == "takeoff":
            self.prev = position
            self.crosstrack = False
        elif done.kind == "loiter_to_alt":
            self.prev = self._climb_exit_start(done, position)
            self.crosstrack = True
            self.climb_exits.append(position)
        else:
            self.prev = (done.x_m, done.y_m, done.z_m)
            self.crosstrack = True
        self.index += 1
        if self.index == self.first_waypoint and self.phase == "takeoff":
            self.phase = "transit"
        if self.index >= len(self.commands):
            self._mission_complete(position)

    def _begin_ending(
        self, target: NavCommand, kind: str, position: tuple[float, float, float]
    ) -> None:
        self.rtl_target = target
        self.prev = position
        self.phase = "ending"
        self.ending_kind = kind
        self._reset_loiter()

    def _reset_loiter(self) -> None:
        self.loiter_swept_rad = 0.0
        self._last_angle = None
        self.flown_radius_samples = []
        self.widest_m = 0.0

    # -- the modes a ground station selects (LOITER, RTL, back to AUTO) ----------------

    def hold(self, target: NavCommand, position: tuple[float, float, float]) -> None:
        """Leave the mission to circle `target` (a loiter, or an RTL's circle home) until
        `resume`: unlimited, and not the mission's ending. The mission keeps its place."""
        self.mode_target = target
        self.prev = position

    def resume(self, position: tuple[float, float, float], index: int | None = None) -> None:
        """Back to the mission (AUTO): its current command, or command `index` (a jump),
        flown from where the aircraft is, as ArduPlane restarts a command it resumes."""
        self.mode_target = None
        if index is not None and not self.done and self.rtl_target is None:
            self.index = index
        self.prev = position
        self.crosstrack = True

    # -- one control period ------------------------------------------------------------

    def update(
        self,
        *,
        x: float,
        y: float,
        z: float,
        v_east: float,
        v_north: float,
        yaw: float,
        pitch: float,
        airborne: bool,
        eas2tas: float,
        dt: float,
        wind_ne: tuple[float, float] = (0.0, 0.0),
    ) -> AutoDemand:
        self.wind_ne = wind_ne
        here = (x, y, z)
        vel_ne = (v_north, v_east)
        target = self.current
        reached: list[int] = []
        steer: float | None = None
        takeoff = target is not None and target.kind == "takeoff"
        min_pitch = 0.0
        now = Period(here=here, vel_ne=vel_ne, yaw=yaw, eas2tas=eas2tas, dt=dt)
        if target is None:
            self.done = True
            lat_acc, height_dem = 0.0, z
        elif target is self.mode_target:
            lat_acc, height_dem = self._fly_circle(target, now)
        elif takeoff:
            min_pitch = self._takeoff_min_pitch_rad(target)
            lat_acc, steer = self._fly_takeoff(target, now, airborne, reached)
            height_dem = target.z_m
        elif target.kind == "waypoint":
            lat_acc, height_dem = self._fly_waypoint(
                target, here, vel_ne, yaw, eas2tas, dt, reached
            )
        elif target.kind == "loiter_to_alt":
            lat_acc, height_dem = self._fly_loiter_to_alt(target, now, reached)
        else:  # loiter, rtl, land
            lat_acc, height_dem = self._fly_ending(target, now, reached)
        height, rate = self.height.update(height_dem, dt)
        limit = self.params.roll_limit_deg
        if takeoff and z - self.home_m[2] < TAKEOFF_LEVEL_HEIGHT_M:
            limit = self.params.level_roll_limit_deg
        bank = math.atan(lat_acc / (G * max(math.cos(pitch), 0.5)))
        bank = max(-math.radians(limit), min(math.radians(limit), bank))
        return AutoDemand(
            phase=self.phase,
            bank_rad=bank,
            height_m=height,
            climb_feedforward_m_s=rate,
            takeoff=takeoff,
            min_pitch_rad=min_pitch,
            on_ground_steer=steer,
            reached=tuple(reached),
            speed_eas_m_s=self._speed_eas(takeoff),
        )

    def _fly_takeoff(
        self, target: NavCommand, now: Period, airborne: bool, reached: list[int]
    ) -> tuple[float, float | None]:
        """(lateral acceleration, nose-wheel heading error on the runway or None) on the
        climb-out; the take-off is done at its height."""
        x, y, z = now.here
        ground_speed = math.hypot(*now.vel_ne)
        self._lock_course(ground_speed, now.dt)
        lat_acc = self._steer_takeoff((y, x), now.vel_ne, now.yaw, ground_speed)
        steer = None if airborne else _wrap_pi(self.held_course_rad - now.yaw)
        if z >= target.z_m:
            reached.append(target.seq)
            self._advance(now.here)
            self.height.reset(z)
        return lat_acc, steer

    def _fly_loiter_to_alt(
        self, target: NavCommand, now: Period, reached: list[int]
    ) -> tuple[float, float]:
        """(lateral acceleration, height demand) round a NAV_LOITER_TO_ALT that the mission
        goes on from: circled until its altitude is reached on the circle, then until the
        course points at the next waypoint within the firmware's margin."""
        x, y, z = now.here
        radius = self._loiter_radius(target, now.eas2tas)
        centre = (target.y_m, target.x_m)
        lat_acc = self._steer_loiter(centre, radius, target.clockwise, (y, x), now.vel_ne, now.yaw)
        height = self._climb_height(target, now)
        if not self.climb_alt_reached:
            if self._on_circle() and abs(z - target.z_m) < self._climb_alt_tolerance_m():
                self.climb_alt_reached = True
                self.climb_swept_rad, self._climb_last_angle = 0.0, None
            return lat_acc, height
        angle = math.atan2(y - target.y_m, x - target.x_m)
        if self._climb_last_angle is not None:
            self.climb_swept_rad += abs(_wrap_pi(angle - self._climb_last_angle))
        self._climb_last_angle = angle
        following = next((c for c in self.commands[self.index + 1 :] if c.kind != "rtl"), None)
        if following is None:
            return lat_acc, height
        gap = math.hypot(following.x_m - target.x_m, following.y_m - target.y_m)
        margin = self._climb_exit_margin_deg(gap, target.radius_m or radius)
        bearing = math.atan2(following.x_m - x, following.y_m - y)
        course = math.atan2(now.vel_ne[1], now.vel_ne[0])
        if math.degrees(abs(_wrap_pi(bearing - course))) <= margin:
            reached.append(target.seq)
            self.climb_alt_reached, self._climb_locked = False, False
            self._advance(now.here)
        return lat_acc, height

    def _fly_ending(
        self, target: NavCommand, now: Period, reached: list[int]
    ) -> tuple[float, float]:
        """(lateral acceleration, height demand) on the mission's ending: the approach to a
        landing (the flare and touchdown are not flown), or the loiter (or RTL) circle
        with its turns measured, half a turn to settle first."""
        x, y, z = now.here
        if self.done:  # flown on past the ending (the vehicle does): not measured again
            return self._fly_circle(target, now) if target.kind != "land" else (0.0, z)
        self.phase = "ending"
        self.ending_kind = self.ending_kind or target.kind
        if target.kind == "land":
            a, b = (self.prev[1], self.prev[0]), (target.y_m, target.x_m)
            lat_acc = self._steer_waypoint(a, b, (y, x), now.vel_ne, now.yaw, now.dt)
            if math.hypot(target.x_m - x, target.y_m - y) < 2.0 * math.hypot(*now.vel_ne):
                reached.append(target.seq)
                self.done = True
            return lat_acc, self._height_along(target, x, y)
        lat_acc, height_dem = self._fly_circle(target, now)
        self._sweep(x, y, target)
        turns = target.turns if target.turns is not None else 1.0
        if self.loiter_swept_rad >= 2.0 * math.pi * (turns + SETTLE_TURNS):
            if target.seq >= 0:
                reached.append(target.seq)
            self.done = True
        return lat_acc, height_dem

    def _fly_circle(self, target: NavCommand, now: Period) -> tuple[float, float]:
        """(lateral acceleration, height demand) round a loiter's (or RTL's) circle at the
        radius the firmware flies: the one law for the mission's ending and the modes."""
        x, y, _ = now.here
        radius = self._loiter_radius(target, now.eas2tas)
        self.loiter_radius_m = radius
        self.loiter_centre_m = (target.x_m, target.y_m)
        centre = (target.y_m, target.x_m)
        lat_acc = self._steer_loiter(centre, radius, target.clockwise, (y, x), now.vel_ne, now.yaw)
        height_dem = self._height_along(target, x, y) if target.kind == "rtl" else target.z_m
        return lat_acc, height_dem

    def _speed_eas(self, takeoff: bool) -> float | None:
        """An airspeed to fly other than the cruise speed (None: the cruise speed)."""
        return None

    def _sweep(self, x: float, y: float, target: NavCommand) -> None:
        """Angle flown round the centre once on the circle, and the radius flown there."""
        if not self._on_circle() and self._last_angle is None:
            return
        angle = math.atan2(y - target.y_m, x - target.x_m)
        if self._last_angle is not None:
            self.loiter_swept_rad += abs(_wrap_pi(angle - self._last_angle))
        self._last_angle = angle
        distance = math.hypot(x - target.x_m, y - target.y_m)
        self.widest_m = max(self.widest_m, distance)
        if self.loiter_swept_rad >= 2.0 * math.pi * SETTLE_TURNS:
            self.flown_radius_samples.append(distance)


@dataclass
class AutoMode(NavMode[AutopilotParams]):
    """The mission's navigation commands run one after another, as ArduPlane runs them."""

    l1: L1Controller = field(init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.l1 = L1Controller(self.params)
        self.height = HeightDemand(self.params)

    def _steer_waypoint(
        self,
        a: tuple[float, float],
        b: tuple[float, float],
        pos: tuple[float, float],
        vel: tuple[float, float],
        yaw: float,
        dt: float,
    ) -> float:
        return self.l1.waypoint(a, b, pos, vel, yaw, dt)

    def _steer_loiter(
        self,
        centre: tuple[float, float],
        radius_m: float,
        clockwise: bool,
        pos: tuple[float, float],
        vel: tuple[float, float],
        yaw: float,
    ) -> float:
        return self.l1.loiter(centre, radius_m, clockwise, pos, vel, yaw)

    def _steer_takeoff(
        self, pos: tuple[float, float], vel: tuple[float, float], yaw: float, speed: float
    ) -> float:
        target = self.held_course_rad
        if self.course_error_rad and speed > COURSE_LOCK_SPEED_M_S:
            # The error is the firmware's whole course error through the air, measured on
            # its SITL in calm air: where this airframe's own sideslip would take the climb
            # back towards the runway, the error is held through the air instead. The
            # wind's drift is not corrected: the firmware holds a heading, and drifts.
            air = (vel[0] - self.wind_ne[0], vel[1] - self.wind_ne[1])
            slip = _wrap_pi(math.atan2(air[1], air[0]) - yaw)
            if slip * self.course_error_rad < 0.0:
                target -= slip
        return self.l1.heading_hold(target, yaw, speed)

    def _on_circle(self) -> bool:
        return self.l1.on_circle

    def _lock_course(self, ground_speed: float, dt: float) -> None:
        if self._course_lock_s >= COURSE_LOCK_DELAY_S:
            return
        if ground_speed > COURSE_LOCK_SPEED_M_S:
            self._course_lock_s += dt
            if self._course_lock_s >= COURSE_LOCK_DELAY_S:
                self.held_course_rad = self.runway_heading_rad + self.course_error_rad

    def _takeoff_min_pitch_rad(self, target: NavCommand) -> float:
        return math.radians(target.pitch_deg or 4.0)

    def _turn_angle_deg(self) -> float:
        """The turn at the waypoint being flown to: the bearing change to the next leg
        (90 degrees when the next command is not a waypoint, as the firmware assumes)."""
        here = self.commands[self.index]
        following = self.commands[self.index + 1] if self.index + 1 < len(self.commands) else None
        if following is None or following.kind != "waypoint":
            return 90.0
        b1 = math.atan2(here.x_m - self.prev[0], here.y_m - self.prev[1])
        b2 = math.atan2(following.x_m - here.x_m, following.y_m - here.y_m)
        return math.degrees(abs(_wrap_pi(b2 - b1)))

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
        x, y, _ = here
        pos_ne = (y, x)
        ground_speed = math.hypot(*vel)
        a = (self.prev[1], self.prev[0]) if self.crosstrack else pos_ne
        b = (target.y_m, target.x_m)
        lat_acc = self.l1.waypoint(a, b, pos_ne, vel, yaw, dt)
        height_dem = self._height_along(target, x, y)
        distance = math.hypot(target.x_m - x, target.y_m - y)
        accept = target.accept_m or turn_distance(
            self.params, eas2tas, ground_speed, self._turn_angle_deg()
        )
        # Past the finish line: the perpendicular to the leg through the waypoint.
        ax, ay = target.x_m - self.prev[0], target.y_m - self.prev[1]
        past = (x - target.x_m) * ax + (y - target.y_m) * ay >= 0.0 and ax * ax + ay * ay > 0
        if distance <= accept or past:
            self._reach_waypoint(target, here, reached)
        return lat_acc, height_dem

    def _loiter_radius(self, target: NavCommand, eas2tas: float) -> float:
        nominal = target.radius_m or abs(self.params.loiter_radius_m)
        return loiter_radius(self.params, nominal, eas2tas, self.cruise_eas_m_s)

    def _mission_complete(self, position: tuple[float, float, float]) -> None:
        self._start_rtl(position)  # ArduPlane: mission complete, changing mode to RTL

    def _climb_height(self, target: NavCommand, now: Period) -> float:
        # Once on the circle (reached_loiter_target) the item's altitude, held from then.
        self._climb_locked = self._climb_locked or self.l1.on_circle
        if self._climb_locked:
            return target.z_m
        return self._height_along(target, now.here[0], now.here[1])

    def _climb_alt_tolerance_m(self) -> float:
        return ardupilot.LOITER_ALT_REACHED_M

    def _climb_exit_margin_deg(self, gap_m: float, radius_m: float) -> float:
        return ardupilot.loiter_exit_margin_deg(gap_m, radius_m, self.climb_swept_rad)

    def _climb_exit_start(
        self, done: NavCommand, position: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        return position  # xtrack: next_WP_loc = current_loc

    def _start_rtl(self, position: tuple[float, float, float]) -> None:
        self._begin_ending(self._rtl_command(position), "rtl", position)

    def _rtl_command(self, position: tuple[float, float, float]) -> NavCommand:
        """ArduPlane's RTL: home at RTL_ALTITUDE above it (-1: the altitude held), circled
        on RTL_RADIUS (0: WP_LOITER_RAD; the sign is the direction)."""
        p = self.params
        altitude = position[2] if p.rtl_altitude_m < 0 else self.home_m[2] + p.rtl_altitude_m
        radius = abs(p.rtl_radius_m) if p.rtl_radius_m != 0 else abs(p.loiter_radius_m)
        clockwise = (p.rtl_radius_m if p.rtl_radius_m != 0 else p.loiter_radius_m) >= 0
        return NavCommand(
            kind="rtl",
            seq=-1,
            x_m=self.home_m[0],
            y_m=self.home_m[1],
            z_m=altitude,
            radius_m=radius,
            clockwise=clockwise,
        )

    def return_to_launch(self, position: tuple[float, float, float]) -> None:
        """RTL mode: home's circle, as the mission's own RTL flies it, until `resume`."""
        self.hold(self._rtl_command(position), position)

    def loiter_here(self, position: tuple[float, float, float]) -> None:
        """LOITER mode: round where the aircraft is, at the altitude it holds, on
        WP_LOITER_RAD (its sign the direction), until `resume`."""
        x, y, z = position
        clockwise = self.params.loiter_radius_m >= 0
        target = NavCommand(kind="loiter", seq=-1, x_m=x, y_m=y, z_m=z, clockwise=clockwise)
        self.hold(target, position)

    def _height_along(self, target: NavCommand, x: float, y: float) -> float:
        """The firmware's glide slope: the altitude moved from the previous waypoint's
        towards the target's in proportion to the along-track distance; a change smaller
        than ALT_SLOPE_MIN is not sloped, nor any with ALT_SLOPE_MIN 0: the target's
        altitude is demanded at once."""
        ax, ay = target.x_m - self.prev[0], target.y_m - self.prev[1]
        length2 = ax * ax + ay * ay
        slope_min = self.params.alt_slope_min_m
        if length2 < 1.0 or slope_min <= 0.0 or abs(target.z_m - self.prev[2]) < slope_min:
            return target.z_m
        t = ((x - self.prev[0]) * ax + (y - self.prev[1]) * ay) / length2
        t = min(max(t, 0.0), 1.0)
        return self.prev[2] + t * (target.z_m - self.prev[2])
