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
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flightsim.aircraft import FT, AircraftState, JSBSimAircraft
from flightsim.airframes import Airframe, airframe_for
from flightsim.autopilot import (
    PHASES,
    AutoDemand,
    AutoMode,
    AutopilotParams,
    HeightDemand,
    ModeParams,
)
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
from mission_planner.atmosphere import tas_from_eas
from mission_planner.firmware import profile_of
from mission_planner.limits import MAX_FLIGHT_S
from mission_planner.mission.model import MavCmd, Mission
from mission_planner.mission.plan_file import PlanDocument
from mission_planner.path.climb import CAPTURE_OFFSETS, plan_takeoff
from mission_planner.path.takeoff import held_course_error_deg
from mission_planner.world.scenario import Scenario
from mission_planner.world.terrain import Terrain

# JSBSim's gear contact points sit about a metre below the reference point.
GROUND_CONTACT_M = 1.0
# Off the ground by this much, the aircraft has lifted off.
LIFTOFF_M = 3.0
# The airframe rotates at this fraction of the cruise speed when TKOFF_ROTATE_SPD is 0
# (the c172p lifts off near 28 m/s: about 0.6 of 45 m/s).
ROTATE_FRACTION = 0.6
# On its wheels ArduPlane asks the steering for a turn rate and turns it into a wheel
# angle as a vehicle on wheels needs: in inverse proportion to the ground speed
# (AP_SteerController, no slower than STEER2SRV_MINSPD, 1 m/s); and without a dedicated
# steering channel, as most airframes and its SITL `plane` are set up, it drives the
# rudder with the same output (servos.cpp). The command per radian of heading error is
# STEER_GAIN at STEER_SPEED_M_S. A constant 1 per radian, on the wheel alone, let every
# airframe weathervane off the runway in a crosswind: in 4 m/s, 19-24 m off the centre
# line for the c172p, 13-16 m for the aerosonde and sprinter, a ground loop for the
# J3Cub (docs/flightsim.md, "The take-off roll in a crosswind").
STEER_GAIN = 4.0
STEER_SPEED_M_S = 20.0
STEER_MIN_SPEED_M_S = 1.0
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
    first leg when the first waypoint is over home; with a spiral climb after the take-off
    (NAV_LOITER_TO_ALT), the heading whose line passes its centre as the planner places
    one (`climb.CAPTURE_OFFSETS`, on the side it turns to)."""
    hx, hy, _ = plan.home_m
    climb = next((c for c in plan.commands[:2] if c.kind == "loiter_to_alt"), None)
    if climb is not None:
        dx, dy = climb.x_m - hx, climb.y_m - hy
        offset = math.asin(
            min(1.0, CAPTURE_OFFSETS[0] * climb.radius_m / max(math.hypot(dx, dy), 1e-6))
        )
        heading = math.atan2(dx, dy) + (-offset if climb.clockwise else offset)
        return math.degrees(heading) % 360.0
    waypoints = [c for c in plan.commands if c.kind == "waypoint"]
    first = waypoints[0]
    if math.hypot(first.x_m - hx, first.y_m - hy) >= FIRST_LEG_MIN_M or len(waypoints) < 2:
        dx, dy = first.x_m - hx, first.y_m - hy
    else:
        dx, dy = waypoints[1].x_m - first.x_m, waypoints[1].y_m - first.y_m
    return math.degrees(math.atan2(dx, dy)) % 360.0


@dataclass(frozen=True, kw_only=True, eq=False)
class FlightSetup:
    """How validation sets up a mission's flight: the airframe chosen for the vehicle, the
    runway heading and climb-out reference (plan.json's, or what the planner would choose
    for these waypoints), and the course error the climb is flown with. `uavplan sitl`
    flies a mission from the same setup, so that it flies validate's prediction."""

    airframe: Airframe
    runway_heading_deg: float | None
    climb_out_m: NDArray[np.float64] | None
    course_error_deg: float


def flight_setup(
    mission: Mission, scenario: Scenario, spec: SimulationSpec, plan: PlanDocument | None = None
) -> FlightSetup:
    """The setup validation flies `mission` with (`FlightSetup`)."""
    route = route_from_mission(mission, scenario)
    heights = route.points_m[:, 2]
    airframe = airframe_for(
        scenario, spec.aircraft, altitudes_m=(float(heights.min()), float(heights.max()))
    )
    planned = plan.waypoints if plan is not None else route.points_m
    heading: float | None = None
    climb: NDArray[np.float64] | None = None
    takeoff = plan.takeoff if plan is not None else None
    if takeoff is not None:
        heading = takeoff.heading_deg
        climb = np.asarray(takeoff.climb_out_enu_m, dtype=float).reshape(-1, 3)
    else:
        planned_climb = plan_takeoff(scenario, route.points_m)
        if planned_climb is not None:
            heading, climb = planned_climb.heading_deg, planned_climb.points_m
    # The climb held off the runway by the course error the firmware was measured to hold,
    # on the side the check finds tighter (takeoff.held_course_error_deg).
    error = held_course_error_deg(scenario, planned, heading) if heading is not None else 0.0
    return FlightSetup(
        airframe=airframe, runway_heading_deg=heading, climb_out_m=climb, course_error_deg=error
    )


class AutoFlight:
    """A mission flown by a firmware's mission model (ArduPlane's AUTO or PX4's mission,
    `flight_guidance`). `step()` advances one control period.

    Validation stops when the mission's ending has been flown (`done`); with `run_on` the
    aircraft flies on as the vehicle does (the SITL): circling its ending, or whatever
    the model's modes (`AutoMode.loiter_here`, `return_to_launch`, `resume`) ask. Where
    the mission sets no airspeed, `cruise_eas_m_s` is the vehicle's own (AIRSPEED_CRUISE;
    None: the scenario's cruise speed)."""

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
        cruise_eas_m_s: float | None = None,
        run_on: bool = False,
    ) -> None:
        self.spec = spec
        self.run_on = run_on
        self.guidance = flight_guidance(mission, spec)
        self.scenario = scenario
        self.plan = plan = nav_plan(mission, scenario)
        self.route = route = route_from_mission(mission, scenario)
        self.path = guidance_path(route, scenario)
        self.params = p = params if params is not None else self._mission_params(mission)
        self.terrain = Terrain.of(scenario)
        self.cruise_eas = plan.cruise_eas_m_s or cruise_eas_m_s
        self.airframe = airframe or self._bare_airframe()
        self.model = self.airframe.model
        self.aircraft = JSBSimAircraft(model=self.model, fdm_rate_hz=spec.fdm_rate_hz)
        self.steps_per_control = max(round(spec.fdm_rate_hz / spec.control_rate_hz), 1)
        self.dt_s = self.steps_per_control * self.aircraft.dt_s
        self._log_every = max(round(spec.control_rate_hz / spec.log_rate_hz), 1)
        hx, hy, _ = plan.home_m
        extent = np.vstack([route.points_m[:, :2], [[hx, hy]]])
        margin = 20000.0  # room for a long climb-out and the way back
        self._project = LocalProjection(
            scenario.frame.geo, extent.min(axis=0) - margin, extent.max(axis=0) + margin
        )
        self.takes_off = plan.commands[0].kind == "takeoff"
        heading = (
            runway_heading_deg
            if runway_heading_deg is not None
            else default_runway_heading_deg(plan)
        )
        self.runway_heading_deg = heading % 360.0
        aircraft_heading = (heading + spec.heading_offset_deg) % 360.0
        first_speed = self._tas(float(route.points_m[1, 2]))
        self._start_aircraft(aircraft_heading, first_speed)
        self.auto = self._mode(mission, math.radians(aircraft_heading), course_error_deg)
        # The steady wind (north, east), which the firmware's own estimate would give.
        towards = math.radians(spec.wind_from_deg + 180.0)
        self._wind_ne = (
            spec.wind_speed_m_s * math.cos(towards),
            spec.wind_speed_m_s * math.sin(towards),
        )
        self._controllers(first_speed)
        self.rotate_speed = p.rotate_speed_m_s or self.airframe.rotate_speed_m_s
        # Below this the climb gives up its minimum pitch for speed (TECS's underspeed).
        self.min_climb_speed = self.airframe.min_climb_speed_m_s
        self.time_limit_s = spec.time_limit_s or self._time_limit()
        self.events: list[WaypointEvent] = []
        self._reached_index: set[int] = set()
        self._seq_index = {seq: i for i, seqs in enumerate(route.seqs) for seq in seqs}
        self.completed = False
        self.timed_out = False
        self.crash: Crash | None = None
        self._rows: list[tuple[float, ...]] = []
        self._steps = 0
        s = self.aircraft.state()
        self._velocity = (s.v_north_fps * FT, s.v_east_fps * FT, s.v_down_fps * FT)
        start = route.points_m[0]
        if not self.takes_off and route.seqs[0]:
            self._event(0, (float(start[0]), float(start[1]), float(start[2])))

    # -- set-up ----------------------------------------------------------------------

    def _mission_params(self, mission: Mission) -> ModeParams:
        """The firmware's parameters as mission.param asks them to be set."""
        if self.guidance == "px4":
            return Px4Params.for_mission(mission, self.scenario)
        return AutopilotParams.for_mission(mission, self.scenario)

    def _bare_airframe(self) -> Airframe:
        """A bare flight's airframe: the model `simulation.aircraft` names, the default
        gains, turns coordinated, the nose up at a fraction of the cruise speed."""
        vehicle = self.scenario.vehicle
        rotate = self.params.rotate_speed_m_s or ROTATE_FRACTION * vehicle.cruise_speed_m_s
        return Airframe(
            model=resolved_model(self.scenario, self.spec),
            description="",
            rotate_speed_m_s=rotate,
            min_climb_speed_m_s=1.1 * rotate,
            turn_efficiency=1.0,
        )

    def _start_aircraft(self, heading_deg: float, first_speed_m_s: float) -> None:
        """JSBSim at rest on the runway at home (a mission that takes off), else trimmed
        in the air at the first waypoint, on the first leg's course."""
        spec, geo = self.spec, self.scenario.frame.geo
        weather: dict[str, Any] = {
            "wind_speed_m_s": spec.wind_speed_m_s,
            "wind_from_deg": spec.wind_from_deg,
            "turbulence": spec.turbulence,
            "turbulence_model": spec.turbulence_model,
            "seed": spec.seed,
        }
        pts = self.route.points_m
        if self.takes_off:
            hx, hy, _ = self.plan.home_m
            ground = float(self.terrain(hx, hy))
            lat, lon, _ = geo.to_geodetic([hx, hy, ground])
            self.trim = self.aircraft.start_on_ground(
                latitude_deg=float(lat),
                longitude_deg=float(lon),
                ground_m=ground,
                heading_deg=heading_deg,
                **weather,
            )
            self.airborne = False
            return
        start = pts[0]
        lat, lon, _ = geo.to_geodetic(start)
        leg = pts[1, :2] - start[:2]
        self.trim = self.aircraft.start(
            latitude_deg=float(lat),
            longitude_deg=float(lon),
            altitude_m=float(start[2]),
            course_deg=math.degrees(math.atan2(leg[0], leg[1])) + spec.heading_offset_deg,
            airspeed_m_s=first_speed_m_s + spec.speed_offset_m_s,
            **weather,
        )
        self.airborne = True

    def _mode(
        self, mission: Mission, runway_rad: float, course_error_deg: float
    ) -> AutoMode | Px4Mode:
        """The firmware's mission model over the mission's navigation commands."""
        p, plan = self.params, self.plan
        common: dict[str, Any] = {
            "commands": plan.commands,
            "home_m": plan.home_m,
            "runway_heading_rad": runway_rad,
            "cruise_eas_m_s": self.cruise_eas or self.scenario.vehicle.cruise_speed_m_s,
            "course_error_rad": math.radians(course_error_deg),
        }
        mode: AutoMode | Px4Mode
        if isinstance(p, Px4Params):
            mode = Px4Mode(params=p, returns=ends_with_return(mission), **common)
        else:
            assert isinstance(p, AutopilotParams)
            mode = AutoMode(params=p, **common)
        if not self.takes_off:
            start = self.route.points_m[0]
            mode.prev = (float(start[0]), float(start[1]), float(start[2]))
        return mode

    def _controllers(self, first_speed_m_s: float) -> None:
        """TECS (trimmed in the air, or for the ground roll) and the attitude loops."""
        p, airframe = self.params, self.airframe
        gains = dataclasses.replace(
            airframe.tecs_gains, height_rate_per_s=1.0 / p.tecs_time_const_s
        )
        v = max(first_speed_m_s, 1.0)
        self.tecs = Tecs(
            gains=gains,
            throttle_trim=self.trim.throttle if self.airborne else 0.6,
            alpha_trim_rad=self.trim.alpha_rad if self.airborne else math.radians(2.0),
            max_climb_rad=math.asin(min(p.tecs_climb_max_m_s / v, 0.9)),
            max_dive_rad=math.asin(min(p.tecs_sink_max_m_s / v, 0.9)),
            speed_m_s=first_speed_m_s if self.airborne else 0.0,
        )
        self.attitude = AttitudeController(
            gains=airframe.attitude_gains,
            aileron_trim=self.trim.aileron,
            elevator_trim=self.trim.elevator,
            rudder_trim=self.trim.rudder,
        )

    def _time_limit(self) -> float:
        """Three times the route's length at cruise, the climb twice, ten minutes more (a
        longer route is flown that long and reported as not completed)."""
        pts = self.route.points_m
        hx, hy, home_z = self.plan.home_m
        length = float(np.sum(np.hypot(*np.diff(pts[:, :2], axis=0).T)))
        length += float(np.hypot(pts[0, 0] - hx, pts[0, 1] - hy))
        length += float(np.hypot(pts[-1, 0] - hx, pts[-1, 1] - hy))  # an RTL, at worst
        climb = max(float(pts[0, 2]) - home_z, 0.0)
        climb_s = climb / 2.0 if self.takes_off else 0.0  # a slow climb, 2 m/s
        cruise = self.scenario.vehicle.cruise_speed_m_s
        return min(3.0 * length / cruise + 2.0 * climb_s + 600.0, MAX_FLIGHT_S)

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

    def position_m(self) -> tuple[float, float, float]:
        """Where the aircraft is: x east, y north (local metres), z AMSL."""
        s = self.aircraft.state()
        x, y = self._project(s.latitude_deg, s.longitude_deg)
        return x, y, s.altitude_ft * FT

    def set_params(self, params: AutopilotParams) -> None:
        """Parameters changed in flight act at once, as in ArduPlane: the navigation's
        (bank limit, radii, L1, the height demand's limits) from the next period."""
        auto = self.auto
        assert isinstance(auto, AutoMode)
        self.params = auto.params = auto.l1.params = params
        assert isinstance(auto.height, HeightDemand)
        auto.height.params = params

    def _event(self, index: int, position: tuple[float, float, float]) -> None:
        if index in self._reached_index:
            return
        self._reached_index.add(index)
        self.events.append(
            WaypointEvent(
                index=index, seqs=self.route.seqs[index], time_s=self.time_s, position_m=position
            )
        )

    def _crashed(self, s: AircraftState, x: float, y: float, h: float, terrain: float) -> bool:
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
            latitude_deg=s.latitude_deg,
            longitude_deg=s.longitude_deg,
            terrain_m=terrain,
            what=what,
        )
        return True

    # -- one control period ------------------------------------------------------------

    def step(self) -> tuple[int, ...]:
        """Fly one control period; the mission seqs the model reached in it."""
        if self.crash is not None or (self.done and not self.run_on):
            return ()
        aircraft = self.aircraft
        s = aircraft.state()
        x, y = self._project(s.latitude_deg, s.longitude_deg)
        h = s.altitude_ft * FT
        terrain = self.terrain.height_at(x, y)
        aircraft.set_ground_m(terrain)
        if not self.airborne and aircraft.height_above_ground_m() > LIFTOFF_M:
            self.airborne = True
        if self._crashed(s, x, y, h, terrain):
            self._log(s, x, y)
            return ()
        demand = self.auto.update(
            x=x,
            y=y,
            z=h,
            v_east=s.v_east_fps * FT,
            v_north=s.v_north_fps * FT,
            yaw=s.yaw_rad,
            pitch=s.pitch_rad,
            airborne=self.airborne,
            eas2tas=tas_from_eas(1.0, h),
            dt=self.dt_s,
            wind_ne=self._wind_ne,
        )
        for seq in demand.reached:
            index = self._seq_index.get(seq)
            if index is not None:
                self._event(index, (x, y, h))
        finishing = self.auto.done and not self.done
        if finishing:
            self.completed = len(self._reached_index) == len(self.route.seqs)
            self.timed_out = not self.completed
        if self._steps % self._log_every == 0 or finishing:
            self._log(s, x, y)
        if finishing and not self.run_on:
            return demand.reached
        self._fly(s, demand)
        self._steps += 1
        if self.time_s >= self.time_limit_s and not self.done:
            self.timed_out = True
        return demand.reached

    def _fly(self, s: AircraftState, demand: AutoDemand) -> None:
        """The inner loops: TECS's throttle and pitch, the attitude loops' surfaces (or
        the nose wheel on the runway), then one control period of JSBSim."""
        aircraft = self.aircraft
        h = s.altitude_ft * FT
        v_d = s.v_down_fps * FT
        speed = s.airspeed_fps * FT
        velocity = (s.v_north_fps * FT, s.v_east_fps * FT, v_d)
        accel_along = acceleration_along(self._velocity, velocity, s, self.dt_s)
        self._velocity = velocity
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
            bank_rad=s.roll_rad,
        )
        # An airframe that slips turns with only a share of the acceleration its bank
        # should give: flown as the bank that gives that share, coordinated.
        bank = math.atan(self.airframe.turn_efficiency * math.tan(demand.bank_rad))
        if underspeed:
            throttle = 1.0
        if demand.takeoff:
            throttle = 1.0
            pitch_dem = self._takeoff_pitch(pitch_dem, speed, demand.min_pitch_rad)
        ground_steer: float | None = None
        if demand.on_ground_steer is not None:
            ground_speed = max(math.hypot(velocity[0], velocity[1]), STEER_MIN_SPEED_M_S)
            gain = STEER_GAIN * STEER_SPEED_M_S / ground_speed
            ground_steer = max(-1.0, min(1.0, gain * demand.on_ground_steer))
            aircraft.steer(ground_steer)
            bank = 0.0
        elif self.airborne:
            aircraft.steer(0.0)
        aileron, elevator, rudder = self.attitude.update(
            dt=self.dt_s,
            bank_demand_rad=bank,
            pitch_demand_rad=pitch_dem,
            roll_rad=s.roll_rad,
            pitch_rad=s.pitch_rad,
            p=s.p_rad_s,
            q=s.q_rad_s,
            r=s.r_rad_s,
            speed_m_s=max(speed, 20.0),
        )
        if ground_steer is not None:
            rudder = -ground_steer  # the steering's output (+rudder yaws left)
        aircraft.command(aileron, elevator, rudder, throttle)
        aircraft.run(self.steps_per_control)

    def _takeoff_pitch(self, pitch_dem: float, speed: float, min_pitch_rad: float) -> float:
        """The take-off's pitch: nose wheel down on the ground roll until rotation speed,
        then at least the item's pitch once fast enough to climb, within TECS_PITCH_MAX."""
        if not self.airborne and speed < self.rotate_speed:
            return 0.0
        pitch_max = math.radians(self.params.pitch_max_deg)
        floor = min_pitch_rad if speed >= self.min_climb_speed else -pitch_max
        return min(max(pitch_dem, floor), pitch_max)

    def _log(self, s: AircraftState, x: float, y: float) -> None:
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
