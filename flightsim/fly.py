"""The flight: a mission flown in JSBSim by L1 guidance and TECS, one control period a step,
along the route smoothed exactly as the checks smoothed the plan (`guidance_path`).

`Flight` is steppable (`step()` advances one control period and returns the waypoints
reached in it), so a MAVLink vehicle can drive the same loop; `fly()` runs it to the end
and returns the `FlightLog`. The local frame is the scenario's (mission_planner.geo);
a polynomial fitted to it over the route's area turns JSBSim's latitude and longitude
into metres each step without a geodesic solve.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, TypedDict

import numpy as np
from numpy.typing import NDArray

from flightsim.aircraft import FT, AircraftState, JSBSimAircraft, Trim
from flightsim.control import AttitudeController, AttitudeGains, Tecs, TecsGains
from flightsim.guidance import L1Gains, L1Guidance
from flightsim.path import FilletPath
from flightsim.route import Route, route_from_mission
from flightsim.settings import SimulationSpec
from mission_planner.errors import FlightError
from mission_planner.geo import GeoFrame
from mission_planner.limits import MAX_FLIGHT_S
from mission_planner.mission.model import Mission
from mission_planner.path.flyable import smooth_path
from mission_planner.world.scenario import Scenario
from mission_planner.world.terrain import Terrain

Array = NDArray[np.float64]
# Within this of the end of the path (or past its finish line) the goal counts as reached.
GOAL_ACCEPTANCE_M = 30.0
# JSBSim's gear contact points sit about a metre below the reference point: within this
# of its ground, the aircraft has touched it.
GROUND_CONTACT_M = 1.0


class LocalProjection:
    """lat/lon -> local metres by a cubic polynomial fitted to GeoFrame.to_local."""

    def __init__(self, frame: GeoFrame, lo_m: Array, hi_m: Array) -> None:
        xs = np.linspace(lo_m[0], hi_m[0], 17)
        ys = np.linspace(lo_m[1], hi_m[1], 17)
        gx, gy = np.meshgrid(xs, ys)
        local = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=-1)
        geo = frame.to_geodetic(local)
        self.lat0, self.lon0 = frame.latitude_deg, frame.longitude_deg
        basis = self._basis(geo[:, 0] - self.lat0, geo[:, 1] - self.lon0)
        coef, *_ = np.linalg.lstsq(basis, local[:, :2], rcond=None)
        residual = float(np.max(np.abs(basis @ coef - local[:, :2])))
        if residual > 0.05:
            raise FlightError(
                f"the flight's area is too large for its local projection: the fit is off by "
                f"{residual:.3f} m (at most 0.05 m)"
            )
        self._cx = [float(c) for c in coef[:, 0]]
        self._cy = [float(c) for c in coef[:, 1]]

    @staticmethod
    def _basis(a: Array, b: Array) -> Array:
        return np.stack([a, b, a * a, a * b, b * b, a**3, a * a * b, a * b * b, b**3], axis=-1)

    def __call__(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        a, b = lat_deg - self.lat0, lon_deg - self.lon0
        aa, ab, bb = a * a, a * b, b * b
        c, d = self._cx, self._cy
        x = c[0] * a + c[1] * b + c[2] * aa + c[3] * ab + c[4] * bb
        x += a * (c[5] * aa + c[6] * ab + c[7] * bb) + c[8] * bb * b
        y = d[0] * a + d[1] * b + d[2] * aa + d[3] * ab + d[4] * bb
        y += a * (d[5] * aa + d[6] * ab + d[7] * bb) + d[8] * bb * b
        return x, y


def sample_row(aircraft: JSBSimAircraft, s: AircraftState, x: float, y: float) -> tuple[float, ...]:
    """One logged sample: time, lat, lon, altitude, x, y, roll, pitch, yaw (rad), TAS,
    throttle: the first `LOG_COLUMNS` of a flight's rows."""
    return (
        aircraft.sim_time_s, s.latitude_deg, s.longitude_deg, s.altitude_ft * FT, x, y,
        s.roll_rad, s.pitch_rad, s.yaw_rad, s.airspeed_fps * FT, aircraft.throttle_position,
    )  # fmt: skip


LOG_COLUMNS = 11


class LogArrays(TypedDict):
    time_s: Array
    latitude_deg: Array
    longitude_deg: Array
    altitude_m: Array
    position_m: Array
    roll_deg: Array
    pitch_deg: Array
    yaw_deg: Array
    airspeed_m_s: Array
    throttle: Array


def log_arrays(rows: NDArray[np.float64]) -> LogArrays:
    """The FlightLog sample fields of `sample_row` rows."""
    return {
        "time_s": rows[:, 0],
        "latitude_deg": rows[:, 1],
        "longitude_deg": rows[:, 2],
        "altitude_m": rows[:, 3],
        "position_m": np.stack([rows[:, 4], rows[:, 5], rows[:, 3]], axis=-1),
        "roll_deg": np.degrees(rows[:, 6]),
        "pitch_deg": np.degrees(rows[:, 7]),
        "yaw_deg": np.degrees(rows[:, 8]) % 360.0,
        "airspeed_m_s": rows[:, 9],
        "throttle": rows[:, 10],
    }


def acceleration_along(
    previous: tuple[float, float, float],
    velocity: tuple[float, float, float],
    s: AircraftState,
    dt: float,
) -> float:
    """Inertial acceleration along the heading and flight path (north-east-down velocities
    a control period apart): with the yaw damper holding sideslip near zero, that is how
    fast the airspeed changes, gusts aside."""
    (v_n, v_e, v_d), (u_n, u_e, u_d) = velocity, previous
    a_n, a_e, a_d = (v_n - u_n) / dt, (v_e - u_e) / dt, (v_d - u_d) / dt
    pitch, yaw = s.pitch_rad, s.yaw_rad
    return math.cos(pitch) * (a_n * math.cos(yaw) + a_e * math.sin(yaw)) - a_d * math.sin(pitch)


@dataclass(frozen=True, kw_only=True)
class WaypointEvent:
    index: int  # index in the route (0 is the start)
    seqs: tuple[int, ...]  # mission items at that point
    time_s: float
    position_m: tuple[float, float, float]


@dataclass(frozen=True, kw_only=True)
class Crash:
    """Where and when the aircraft met the ground: the scenario's terrain, or JSBSim's own
    ground (sea level) under it. The flight ends there."""

    time_s: float
    position_m: tuple[float, float, float]  # x east, y north, z AMSL
    latitude_deg: float
    longitude_deg: float
    terrain_m: float  # the scenario's terrain height there, AMSL
    what: str  # "terrain" or "ground contact"

    def describe(self) -> str:
        x, y, z = self.position_m
        return (
            f"crashed ({self.what}) at {self.time_s:.1f} s, at ({x:.0f}, {y:.0f}) m, "
            f"{z:.0f} m AMSL over terrain at {self.terrain_m:.0f} m"
        )


@dataclass(frozen=True, kw_only=True)
class EndingFlown:
    """The mission's ending as it was flown: the loiter (or RTL circle) round its centre."""

    kind: str  # "loiter", "rtl" or "land"
    center_m: tuple[float, float] | None
    radius_checked_m: float | None  # the loiter item's radius: what the checks used
    radius_commanded_m: float | None  # what the autopilot flew it as (loiter_radius)
    radius_flown_m: float | None  # mean distance from the centre once on the circle
    widest_m: float | None  # the farthest from the centre since the ending began
    circle_completed: bool


@dataclass(frozen=True, kw_only=True, eq=False)
class FlightLog:
    """What the aircraft did, sampled at the log rate; angles in degrees, local metres."""

    time_s: Array
    latitude_deg: Array
    longitude_deg: Array
    altitude_m: Array
    position_m: Array  # (N, 3) x east, y north, z AMSL
    roll_deg: Array
    pitch_deg: Array
    yaw_deg: Array
    airspeed_m_s: Array
    throttle: Array
    events: tuple[WaypointEvent, ...]
    route: Route
    path: FilletPath
    completed: bool
    crash: Crash | None
    sim_time_s: float
    wall_time_s: float
    spec: SimulationSpec
    aircraft: str
    trim: Trim
    # The ArduPlane model's extras (the fillet follower flies the legs only).
    phase_index: NDArray[np.int8] | None = None  # per sample, into flightsim.autopilot.PHASES
    guidance: str = "fillet"
    takeoff_heading_deg: float | None = None
    ending: EndingFlown | None = None
    home_m: tuple[float, float, float] | None = None

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / max(self.wall_time_s, 1e-9)


def guidance_path(
    route: Route, scenario: Scenario, *, turn_radius_m: float | None = None
) -> FilletPath:
    """The path the guidance follows: the route smoothed exactly as the checks smooth a
    plan (`smooth_path`: R_min fillets, the altitude fitted to the climb and dive limits),
    so the aircraft flies the path that was checked and is scored against it."""
    return FilletPath.of(smooth_path(route.points_m, scenario, turn_radius_m=turn_radius_m))


def resolved_model(scenario: Scenario, spec: SimulationSpec) -> str:
    """The JSBSim model `simulation.aircraft` names ("auto": the airframe chosen for the
    scenario's vehicle, flightsim.airframes)."""
    if spec.aircraft != "auto":
        return spec.aircraft
    from flightsim.airframes import airframe_for  # the envelope probes load JSBSim models

    return airframe_for(scenario, spec.aircraft).model


def airframe_gains(
    model: str, l1: L1Gains | None, tecs: TecsGains | None, attitude: AttitudeGains | None
) -> tuple[L1Gains | None, TecsGains, AttitudeGains]:
    """The gains a flight on `model` is flown with: those given, else the airframe's
    (flightsim.airframes), else the defaults."""
    from flightsim.airframes import named_airframe  # it loads the envelope's probes

    airframe = named_airframe(model)
    if airframe is None:
        return l1, tecs or TecsGains(), attitude or AttitudeGains()
    return (
        l1 or airframe.l1_gains,
        tecs or airframe.tecs_gains,
        attitude or airframe.attitude_gains,
    )


class Flight:
    """A mission being flown. `step()` advances one control period."""

    def __init__(
        self,
        route: Route,
        scenario: Scenario,
        spec: SimulationSpec,
        *,
        turn_radius_m: float | None = None,
        l1_gains: L1Gains | None = None,
        tecs_gains: TecsGains | None = None,
        attitude_gains: AttitudeGains | None = None,
    ) -> None:
        vehicle = scenario.vehicle
        self.route = route
        self.spec = spec
        self.path = guidance_path(route, scenario, turn_radius_m=turn_radius_m)
        pts = route.points_m
        margin = 5000.0
        self._project = LocalProjection(
            scenario.frame.geo, pts[:, :2].min(axis=0) - margin, pts[:, :2].max(axis=0) + margin
        )
        self.model = resolved_model(scenario, spec)
        self.aircraft = JSBSimAircraft(model=self.model, fdm_rate_hz=spec.fdm_rate_hz)
        l1_gains, tecs_gains, attitude_gains = airframe_gains(
            self.model, l1_gains, tecs_gains, attitude_gains
        )
        self.steps_per_control = max(round(spec.fdm_rate_hz / spec.control_rate_hz), 1)
        self.dt_s = self.steps_per_control * self.aircraft.dt_s
        self._log_every = max(round(spec.control_rate_hz / spec.log_rate_hz), 1)
        start = pts[0]
        first_leg = pts[1, :2] - start[:2]
        course = math.degrees(math.atan2(first_leg[0], first_leg[1]))
        geo = scenario.frame.geo.to_geodetic(start)
        self.trim = self.aircraft.start(
            latitude_deg=float(geo[0]),
            longitude_deg=float(geo[1]),
            altitude_m=float(start[2]),
            course_deg=course,
            airspeed_m_s=route.speeds_m_s[1],
            wind_speed_m_s=spec.wind_speed_m_s,
            wind_from_deg=spec.wind_from_deg,
            turbulence=spec.turbulence,
            turbulence_model=spec.turbulence_model,
            seed=spec.seed,
        )
        self.guidance = L1Guidance(
            self.path, gains=l1_gains or L1Gains(), max_bank_rad=math.radians(spec.max_bank_deg)
        )
        self.tecs = Tecs(
            gains=tecs_gains or TecsGains(),
            throttle_trim=self.trim.throttle,
            alpha_trim_rad=self.trim.alpha_rad,
            max_climb_rad=math.radians(vehicle.max_climb_deg),
            max_dive_rad=math.radians(vehicle.max_dive_deg),
            speed_m_s=route.speeds_m_s[1],
        )
        self.attitude = AttitudeController(
            gains=attitude_gains or AttitudeGains(),
            aileron_trim=self.trim.aileron,
            elevator_trim=self.trim.elevator,
            rudder_trim=self.trim.rudder,
        )
        cruise = vehicle.cruise_speed_m_s
        self.time_limit_s = spec.time_limit_s or min(
            3.0 * self.path.length_m / cruise + 60.0, MAX_FLIGHT_S
        )  # a longer route is flown that long and reported as not completed
        self.next_waypoint = 1  # route index of the waypoint being flown to
        self.events: list[WaypointEvent] = []
        self.completed = False
        self.timed_out = False
        self.crash: Crash | None = None
        self.terrain = Terrain.of(scenario)
        self._steps = 0
        self._rows: list[tuple[float, ...]] = []
        state = self.aircraft.state()
        self._velocity = (state.v_north_fps * FT, state.v_east_fps * FT, state.v_down_fps * FT)
        if route.seqs[0]:  # the mission's first waypoint is the start
            x0, y0, z0 = (float(v) for v in start)
            self.events.append(
                WaypointEvent(index=0, seqs=route.seqs[0], time_s=0.0, position_m=(x0, y0, z0))
            )

    @property
    def done(self) -> bool:
        return self.completed or self.timed_out or self.crash is not None

    @property
    def time_s(self) -> float:
        return self.aircraft.sim_time_s

    def _log(self, s: AircraftState, x: float, y: float) -> None:
        self._rows.append(sample_row(self.aircraft, s, x, y))

    def actuate(
        self, bank_rad: float, pitch_rad: float, throttle: float, s: Any, speed_m_s: float
    ) -> None:
        """Inner loops: attitude demands to surfaces, then one control period of JSBSim.
        `s` is the aircraft state vector of this control period."""
        aileron, elevator, rudder = self.attitude.update(
            dt=self.dt_s,
            bank_demand_rad=bank_rad,
            pitch_demand_rad=pitch_rad,
            roll_rad=s.roll_rad,
            pitch_rad=s.pitch_rad,
            p=s.p_rad_s,
            q=s.q_rad_s,
            r=s.r_rad_s,
            speed_m_s=speed_m_s,
        )
        self.aircraft.command(aileron, elevator, rudder, throttle)
        self.aircraft.run(self.steps_per_control)

    def step(self) -> list[WaypointEvent]:
        """Fly one control period; the waypoints reached in it."""
        if self.done:
            return []
        s = self.aircraft.state()
        x, y = self._project(s.latitude_deg, s.longitude_deg)
        h = s.altitude_ft * FT
        v_n, v_e, v_d = s.v_north_fps * FT, s.v_east_fps * FT, s.v_down_fps * FT
        speed = s.airspeed_fps * FT
        if self._crashed(s, x, y, h):
            self._log(s, x, y)
            return []
        lateral = self.guidance.update(x, y, v_e, v_n)
        tracker = self.guidance.tracker
        events = self._reached(tracker.station_m, tracker.beyond_end_m, x, y, h)
        if self._steps % self._log_every == 0 or self.completed:
            self._log(s, x, y)
        if self.completed:
            self.events.extend(events)
            return events
        station = tracker.station_m
        height_dem, slope = self.path.altitude_at(station)
        ground_speed = math.hypot(v_n, v_e)
        accel_along = acceleration_along(self._velocity, (v_n, v_e, v_d), s, self.dt_s)
        self._velocity = (v_n, v_e, v_d)
        leg = min(self.next_waypoint, len(self.route.speeds_m_s) - 1)
        throttle, pitch_dem = self.tecs.update(
            dt=self.dt_s,
            height_m=h,
            climb_m_s=-v_d,
            speed_m_s=speed,
            accel_along_m_s2=accel_along,
            height_demand_m=height_dem,
            climb_feedforward_m_s=slope * ground_speed,
            speed_demand_m_s=self.route.speeds_m_s[leg],
            bank_rad=s.roll_rad,
        )
        self.actuate(lateral.bank_rad, pitch_dem, throttle, s, speed)
        self._steps += 1
        if self.time_s >= self.time_limit_s:
            self.timed_out = True
        self.events.extend(events)
        return events

    def _crashed(self, s: AircraftState, x: float, y: float, h: float) -> bool:
        """Below the scenario's terrain, or on JSBSim's ground: the flight ends as a crash
        (a flight that ran along the sea-level ground under the terrain used to 'complete')."""
        terrain = self.terrain.height_at(x, y)
        if h <= terrain:
            what = "terrain"
        elif self.aircraft.height_above_ground_m() <= GROUND_CONTACT_M:
            what = "ground contact"
        else:
            return False
        self.crash = Crash(
            time_s=self.time_s,
            position_m=(x, y, h),
            latitude_deg=s.latitude_deg,
            longitude_deg=s.longitude_deg,
            terrain_m=terrain,
            what=what,
        )
        return True

    def _reached(
        self, station: float, beyond_end: float, x: float, y: float, h: float
    ) -> list[WaypointEvent]:
        """ArduPlane-style: a waypoint is passed once the aircraft crosses its finish line
        (here: the station of the fillet's midpoint); the goal also within the acceptance
        radius of its end."""
        out: list[WaypointEvent] = []
        last = len(self.route.points_m) - 1
        stations = self.path.stations_m
        while self.next_waypoint <= last:
            i = self.next_waypoint
            if i < last:
                passed = station >= stations[i]
            else:
                gx, gy = self.route.points_m[i, :2]
                passed = beyond_end > 0.0 or math.hypot(x - gx, y - gy) < GOAL_ACCEPTANCE_M
            if not passed:
                break
            out.append(
                WaypointEvent(
                    index=i, seqs=self.route.seqs[i], time_s=self.time_s, position_m=(x, y, h)
                )
            )
            self.next_waypoint += 1
            if i == last:
                self.completed = True
        return out

    def log(self, *, wall_time_s: float = 0.0) -> FlightLog:
        rows = np.array(self._rows, dtype=float)
        return FlightLog(
            **log_arrays(rows),
            events=tuple(self.events),
            route=self.route,
            path=self.path,
            completed=self.completed,
            crash=self.crash,
            sim_time_s=self.time_s,
            wall_time_s=wall_time_s,
            spec=self.spec,
            aircraft=self.model,
            trim=self.trim,
        )


def fly(
    mission: Mission,
    scenario: Scenario,
    spec: SimulationSpec | None = None,
    *,
    turn_radius_m: float | None = None,
) -> FlightLog:
    """Fly `mission` (as uploaded) over `scenario` until the goal is passed or time runs out."""
    started = time.perf_counter()
    route = route_from_mission(mission, scenario)
    flight = Flight(
        route, scenario, spec or SimulationSpec.model_validate({}), turn_radius_m=turn_radius_m
    )
    while not flight.done:
        flight.step()
    return flight.log(wall_time_s=time.perf_counter() - started)
