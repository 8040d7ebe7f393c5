"""The whole flight as the autopilot flies it: from the armed vehicle on the runway (when
the mission takes off) through the take-off, the transit to the first waypoint, the legs
and the ending, steered by the firmware's mission model over JSBSim, whose ground is kept
at the scenario's terrain under the aircraft: `flightsim.autopilot.AutoMode` (ArduPlane's
AUTO: L1, TECS shaping) or `flightsim.px4.Px4Mode` (PX4's mission: NPFG, Navigator's
acceptance, TECS's reference), chosen by `simulation.guidance` (`auto`: the mission's
firmware). A mission without NAV_TAKEOFF starts airborne at its first waypoint.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from flightsim.aircraft import FT, JSBSimAircraft
from flightsim.airframes import Airframe
from flightsim.autopilot import PHASES, AutoMode, AutopilotParams, ModeParams
from flightsim.control import AttitudeController, Tecs
from flightsim.fly import (
    LOG_COLUMNS,
    Crash,
    EndingFlown,
    FlightLog,
    LocalProjection,
    WaypointEvent,
    acceleration_along,
    guidance_path,
    log_arrays,
    resolved_model,
    sample_row,
)
from flightsim.px4 import Px4Mode, Px4Params
from flightsim.route import NavPlan, nav_plan, route_from_mission
from flightsim.settings import SimulationSpec
from mission_planner.firmware import profile_of
from mission_planner.limits import MAX_FLIGHT_S
from mission_planner.mission.model import MavCmd, Mission
from mission_planner.mission.params import tas_from_eas
from mission_planner.world.scenario import Scenario
from mission_planner.world.terrain import Terrain

# JSBSim's gear contact points sit about a metre below the reference point.
GROUND_CONTACT_M = 1.0
# Off the ground by this much, the aircraft has lifted off.
LIFTOFF_M = 3.0
# The airframe rotates at this fraction of the cruise speed when TKOFF_ROTATE_SPD is 0
# (the c172p lifts off near 28 m/s: about 0.6 of 45 m/s).
ROTATE_FRACTION = 0.6
STEER_GAIN = 1.0  # nose-wheel command per radian of heading error
FIRST_LEG_MIN_M = 50.0  # closer than this, home and the first waypoint share a point
_ENDINGS = {
    MavCmd.NAV_LOITER_UNLIM,
    MavCmd.NAV_LOITER_TURNS,
    MavCmd.NAV_LOITER_TIME,
    MavCmd.NAV_LOITER_TO_ALT,
    MavCmd.NAV_RETURN_TO_LAUNCH,
    MavCmd.NAV_LAND,
}


def flight_guidance(mission: Mission, spec: SimulationSpec) -> str:
    """The firmware model a mission is flown with: `simulation.guidance`, where `auto` is
    the mission's own firmware (a PX4 export flown as PX4, an ArduPilot one as ArduPlane)."""
    if spec.guidance == "auto":
        return profile_of(mission.firmware).flight_model
    if spec.guidance not in ("arduplane", "px4"):
        raise ValueError(f"the whole flight has no {spec.guidance!r} model")
    return spec.guidance


def ends_with_return(mission: Mission) -> bool:
    """Whether the mission's first ending item is NAV_RETURN_TO_LAUNCH."""
    ending = next((i for i in mission.mission_items if i.command in _ENDINGS), None)
    return ending is not None and ending.command == MavCmd.NAV_RETURN_TO_LAUNCH


def default_runway_heading_deg(plan: NavPlan) -> float:
    """The default runway heading: from home towards the first waypoint, or along the
    first leg when the first waypoint is over home."""
    hx, hy, _ = plan.home_m
    waypoints = [c for c in plan.commands if c.kind == "waypoint"]
    first = waypoints[0]
    if math.hypot(first.x_m - hx, first.y_m - hy) >= FIRST_LEG_MIN_M or len(waypoints) < 2:
        dx, dy = first.x_m - hx, first.y_m - hy
    else:
        dx, dy = waypoints[1].x_m - first.x_m, waypoints[1].y_m - first.y_m
    return math.degrees(math.atan2(dx, dy)) % 360.0


class AutoFlight:
    """A mission flown by a firmware's mission model (ArduPlane's AUTO or PX4's mission,
    `flight_guidance`). `step()` advances one control period."""

    def __init__(
        self,
        mission: Mission,
        scenario: Scenario,
        spec: SimulationSpec,
        *,
        runway_heading_deg: float | None = None,
        course_error_deg: float = 0.0,
        params: AutopilotParams | Px4Params | None = None,
        airframe: Airframe | None = None,
    ) -> None:
        self.spec = spec
        self.guidance = flight_guidance(mission, spec)
        self.scenario = scenario
        self.plan = plan = nav_plan(mission, scenario)
        self.route = route = route_from_mission(mission, scenario)
        self.path = guidance_path(route, scenario)
        p: ModeParams
        if params is not None:
            p = params
        elif self.guidance == "px4":
            p = Px4Params.for_mission(mission, scenario)
        else:
            p = AutopilotParams.for_mission(mission, scenario)
        self.params = p
        self.terrain = Terrain.of(scenario)
        vehicle = scenario.vehicle
        self.cruise_eas = plan.cruise_eas_m_s
        if airframe is None:
            # A bare flight: the model `simulation.aircraft` names, the default gains,
            # turns coordinated, the nose up at a fraction of the cruise speed.
            rotate = p.rotate_speed_m_s or ROTATE_FRACTION * vehicle.cruise_speed_m_s
            airframe = Airframe(
                model=resolved_model(scenario, spec),
                description="",
                rotate_speed_m_s=rotate,
                min_climb_speed_m_s=1.1 * rotate,
                turn_efficiency=1.0,
            )
        self.airframe = airframe
        self.model = airframe.model
        self.aircraft = JSBSimAircraft(model=self.model, fdm_rate_hz=spec.fdm_rate_hz)
        self.steps_per_control = max(round(spec.fdm_rate_hz / spec.control_rate_hz), 1)
        self.dt_s = self.steps_per_control * self.aircraft.dt_s
        self._log_every = max(round(spec.control_rate_hz / spec.log_rate_hz), 1)
        pts = route.points_m
        hx, hy, home_z = plan.home_m
        extent = np.vstack([pts[:, :2], [[hx, hy]]])
        margin = 20000.0  # room for a long climb-out and the way back
        self._project = LocalProjection(
            scenario.frame.geo, extent.min(axis=0) - margin, extent.max(axis=0) + margin
        )
        commands = plan.commands
        self.takes_off = commands[0].kind == "takeoff"
        heading = (
            runway_heading_deg
            if runway_heading_deg is not None
            else default_runway_heading_deg(plan)
        )
        self.runway_heading_deg = heading % 360.0
        aircraft_heading = (heading + spec.heading_offset_deg) % 360.0
        first_speed = self._tas(float(pts[1, 2]))
        if self.takes_off:
            ground = float(self.terrain(hx, hy))
            geo = scenario.frame.geo.to_geodetic([hx, hy, ground])
            self.trim = self.aircraft.start_on_ground(
                latitude_deg=float(geo[0]),
                longitude_deg=float(geo[1]),
                ground_m=ground,
                heading_deg=aircraft_heading,
                wind_speed_m_s=spec.wind_speed_m_s,
                wind_from_deg=spec.wind_from_deg,
                turbulence=spec.turbulence,
                turbulence_model=spec.turbulence_model,
                seed=spec.seed,
            )
            self.airborne = False
        else:
            start = pts[0]
            geo = scenario.frame.geo.to_geodetic(start)
            leg = pts[1, :2] - start[:2]
            course = math.degrees(math.atan2(leg[0], leg[1])) + spec.heading_offset_deg
            self.trim = self.aircraft.start(
                latitude_deg=float(geo[0]),
                longitude_deg=float(geo[1]),
                altitude_m=float(start[2]),
                course_deg=course,
                airspeed_m_s=first_speed + spec.speed_offset_m_s,
                wind_speed_m_s=spec.wind_speed_m_s,
                wind_from_deg=spec.wind_from_deg,
                turbulence=spec.turbulence,
                turbulence_model=spec.turbulence_model,
                seed=spec.seed,
            )
            self.airborne = True
        self.auto: AutoMode | Px4Mode
        home = (hx, hy, home_z)
        runway = math.radians(aircraft_heading)
        cruise = self.cruise_eas or vehicle.cruise_speed_m_s
        if isinstance(p, Px4Params):
            self.auto = Px4Mode(
                commands=commands,
                params=p,
                home_m=home,
                runway_heading_rad=runway,
                cruise_eas_m_s=cruise,
                course_error_rad=math.radians(course_error_deg),
                returns=ends_with_return(mission),
            )
        else:
            assert isinstance(p, AutopilotParams)
            self.auto = AutoMode(
                commands=commands,
                params=p,
                home_m=home,
                runway_heading_rad=runway,
                cruise_eas_m_s=cruise,
                course_error_rad=math.radians(course_error_deg),
            )
        # The steady wind (north, east), which the firmware's own estimate would give.
        towards = math.radians(spec.wind_from_deg + 180.0)
        self._wind_ne = (
            spec.wind_speed_m_s * math.cos(towards),
            spec.wind_speed_m_s * math.sin(towards),
        )
        if not self.takes_off:
            self.auto.prev = (float(pts[0, 0]), float(pts[0, 1]), float(pts[0, 2]))
        gains = dataclasses.replace(
            airframe.tecs_gains, height_rate_per_s=1.0 / p.tecs_time_const_s
        )
        v = max(first_speed, 1.0)
        self.tecs = Tecs(
            gains=gains,
            throttle_trim=self.trim.throttle if self.airborne else 0.6,
            alpha_trim_rad=self.trim.alpha_rad if self.airborne else math.radians(2.0),
            max_climb_rad=math.asin(min(p.tecs_climb_max_m_s / v, 0.9)),
            max_dive_rad=math.asin(min(p.tecs_sink_max_m_s / v, 0.9)),
            speed_m_s=first_speed if self.airborne else 0.0,
        )
        self.attitude = AttitudeController(
            gains=airframe.attitude_gains,
            aileron_trim=self.trim.aileron,
            elevator_trim=self.trim.elevator,
            rudder_trim=self.trim.rudder,
        )
        self.rotate_speed = p.rotate_speed_m_s or airframe.rotate_speed_m_s
        # Below this the climb gives up its minimum pitch for speed (TECS's underspeed).
        self.min_climb_speed = airframe.min_climb_speed_m_s
        length = float(np.sum(np.hypot(*np.diff(pts[:, :2], axis=0).T)))
        length += float(np.hypot(pts[0, 0] - hx, pts[0, 1] - hy))
        length += float(np.hypot(pts[-1, 0] - hx, pts[-1, 1] - hy))  # an RTL, at worst
        climb = max(float(pts[0, 2]) - home_z, 0.0)
        climb_s = climb / 2.0 if self.takes_off else 0.0  # a slow climb, 2 m/s
        self.time_limit_s = spec.time_limit_s or min(
            3.0 * length / vehicle.cruise_speed_m_s + 2.0 * climb_s + 600.0, MAX_FLIGHT_S
        )  # a longer route is flown that long and reported as not completed
        self.events: list[WaypointEvent] = []
        self._reached_index: set[int] = set()
        self._seq_index = {seq: i for i, seqs in enumerate(route.seqs) for seq in seqs}
        self.completed = False
        self.timed_out = False
        self.crash: Crash | None = None
        self._rows: list[tuple[float, ...]] = []
        self._steps = 0
        s = self.aircraft.state()
        self._velocity = (s[3] * FT, s[4] * FT, s[5] * FT)
        if not self.takes_off and route.seqs[0]:
            self._event(0, (float(pts[0, 0]), float(pts[0, 1]), float(pts[0, 2])))

    # -- helpers ---------------------------------------------------------------------

    def _tas(self, altitude_m: float) -> float:
        if self.cruise_eas is None:
            return self.scenario.vehicle.cruise_speed_m_s
        return tas_from_eas(self.cruise_eas, altitude_m)

    @property
    def done(self) -> bool:
        return self.completed or self.timed_out or self.crash is not None

    @property
    def time_s(self) -> float:
        return self.aircraft.sim_time_s

    def _event(self, index: int, position: tuple[float, float, float]) -> None:
        if index in self._reached_index:
            return
        self._reached_index.add(index)
        self.events.append(
            WaypointEvent(
                index=index, seqs=self.route.seqs[index], time_s=self.time_s, position_m=position
            )
        )

    def _crashed(self, s: list[float], x: float, y: float, h: float, terrain: float) -> bool:
        if not self.airborne:
            return False
        # JSBSim's ground is the scenario's terrain here: the gear touching it is meeting
        # the terrain (except at the end of a landing).
        touching = self.aircraft.height_above_ground_m() <= GROUND_CONTACT_M
        if not (h <= terrain or touching) or (touching and self.auto.ending_kind == "land"):
            return False
        what = "terrain"
        self.crash = Crash(
            time_s=self.time_s,
            position_m=(x, y, h),
            latitude_deg=s[0],
            longitude_deg=s[1],
            terrain_m=terrain,
            what=what,
        )
        return True

    # -- one control period ------------------------------------------------------------

    def step(self) -> None:
        if self.done:
            return
        aircraft = self.aircraft
        s = aircraft.state()
        x, y = self._project(s[0], s[1])
        h = s[2] * FT
        terrain = float(self.terrain(x, y))
        aircraft.set_ground_m(terrain)
        v_n, v_e, v_d = s[3] * FT, s[4] * FT, s[5] * FT
        speed = s[12] * FT
        if not self.airborne and aircraft.height_above_ground_m() > LIFTOFF_M:
            self.airborne = True
        if self._crashed(s, x, y, h, terrain):
            self._log(s, x, y)
            return
        eas2tas = tas_from_eas(1.0, h)
        demand = self.auto.update(
            x=x,
            y=y,
            z=h,
            v_east=v_e,
            v_north=v_n,
            yaw=s[8],
            pitch=s[7],
            airborne=self.airborne,
            eas2tas=eas2tas,
            dt=self.dt_s,
            wind_ne=self._wind_ne,
        )
        for seq in demand.reached:
            index = self._seq_index.get(seq)
            if index is not None:
                self._event(index, (x, y, h))
        if self.auto.done:
            self.completed = len(self._reached_index) == len(self.route.seqs)
            self.timed_out = not self.completed
        if self._steps % self._log_every == 0 or self.done:
            self._log(s, x, y)
        if self.done:
            return
        accel_along = acceleration_along(self._velocity, (v_n, v_e, v_d), s, self.dt_s)
        self._velocity = (v_n, v_e, v_d)
        # TECS's underspeed: below the least climbing speed the height demand is let go
        # and pitch flies for speed alone, at full throttle.
        underspeed = self.airborne and speed < self.min_climb_speed
        throttle, pitch_dem = self.tecs.update(
            dt=self.dt_s,
            height_m=h,
            climb_m_s=-v_d,
            speed_m_s=speed,
            accel_along_m_s2=accel_along,
            height_demand_m=h if underspeed else demand.height_m,
            climb_feedforward_m_s=0.0 if underspeed else demand.climb_feedforward_m_s,
            speed_demand_m_s=(
                self._tas(h)
                if demand.speed_eas_m_s is None
                else max(tas_from_eas(demand.speed_eas_m_s, h), self.min_climb_speed)
            ),
            bank_rad=s[6],
        )
        # An airframe that slips turns with only a share of the acceleration its bank
        # should give: flown as the bank that gives that share, coordinated.
        bank = math.atan(self.airframe.turn_efficiency * math.tan(demand.bank_rad))
        if underspeed:
            throttle = 1.0
        if demand.takeoff:
            throttle = 1.0
            if not self.airborne and speed < self.rotate_speed:
                pitch_dem = 0.0  # the ground roll: nose wheel down until rotation speed
            else:
                pitch_max = math.radians(self.params.pitch_max_deg)
                floor = demand.min_pitch_rad if speed >= self.min_climb_speed else -pitch_max
                pitch_dem = min(max(pitch_dem, floor), pitch_max)
        if demand.on_ground_steer is not None:
            aircraft.steer(max(-1.0, min(1.0, STEER_GAIN * demand.on_ground_steer)))
            bank = 0.0
        elif self.airborne:
            aircraft.steer(0.0)
        aileron, elevator, rudder = self.attitude.update(
            dt=self.dt_s,
            bank_demand_rad=bank,
            pitch_demand_rad=pitch_dem,
            roll_rad=s[6],
            pitch_rad=s[7],
            p=s[9],
            q=s[10],
            r=s[11],
            speed_m_s=max(speed, 20.0),
        )
        aircraft.command(aileron, elevator, rudder, throttle)
        aircraft.run(self.steps_per_control)
        self._steps += 1
        if self.time_s >= self.time_limit_s:
            self.timed_out = True

    def _log(self, s: list[float], x: float, y: float) -> None:
        phase = float(PHASES.index(self.auto.phase))
        self._rows.append((*sample_row(self.aircraft, s, x, y), phase))

    def ending(self) -> EndingFlown | None:
        auto = self.auto
        if auto.ending_kind is None:
            return None
        samples = auto.flown_radius_samples
        loiter = next((c for c in self.plan.commands if c.kind == "loiter"), None)
        centre = auto.loiter_centre_m
        checked = None
        if auto.ending_kind == "loiter" and loiter is not None:
            # The radius the ending checks held clear: the item's as ArduPlane flies it.
            from mission_planner.path.ending import loiter_radii

            exported = loiter.radius_m or abs(self.params.loiter_radius_m)
            checked = loiter_radii(
                self.scenario, exported, loiter.z_m, airspeed_eas_m_s=self.cruise_eas
            ).flown_m
        return EndingFlown(
            kind=auto.ending_kind,
            center_m=centre,
            radius_checked_m=checked,
            radius_commanded_m=auto.loiter_radius_m,
            radius_flown_m=float(np.mean(samples)) if samples else None,
            widest_m=auto.widest_m if centre is not None else None,
            circle_completed=auto.done and auto.ending_kind != "land",
        )

    def log(self, *, wall_time_s: float = 0.0) -> FlightLog:
        rows = np.array(self._rows, dtype=float)
        return FlightLog(
            **log_arrays(rows),
            phase_index=rows[:, LOG_COLUMNS].astype(np.int8),
            events=tuple(self.events),
            route=self.route,
            path=self.path,
            completed=self.completed and self.crash is None,
            crash=self.crash,
            sim_time_s=self.time_s,
            wall_time_s=wall_time_s,
            spec=self.spec,
            aircraft=self.model,
            trim=self.trim,
            guidance=self.guidance,
            takeoff_heading_deg=self.runway_heading_deg if self.takes_off else None,
            ending=self.ending(),
            home_m=self.plan.home_m,
        )


def fly_auto(
    mission: Mission,
    scenario: Scenario,
    spec: SimulationSpec,
    *,
    runway_heading_deg: float | None = None,
    course_error_deg: float = 0.0,
    params: AutopilotParams | Px4Params | None = None,
    airframe: Airframe | None = None,
) -> FlightLog:
    """Fly `mission` as its autopilot would (`flight_guidance`: ArduPlane's AUTO or PX4's
    mission), from the runway to the ending. ArduPlane's climb holds the runway heading
    plus `course_error_deg` once it has locked its course; PX4's follows the line to its
    take-off item turned by it."""
    started = time.perf_counter()
    flight = AutoFlight(
        mission,
        scenario,
        spec,
        runway_heading_deg=runway_heading_deg,
        course_error_deg=course_error_deg,
        params=params,
        airframe=airframe,
    )
    while not flight.done:
        flight.step()
    return flight.log(wall_time_s=time.perf_counter() - started)
