"""The SITL vehicle: an ArduPlane-like MAVLink autopilot whose aircraft is the validation
flight's JSBSim model, paced against the wall clock (`speedup` times real time).

Modes are ArduPlane's custom modes (so MAVProxy and QGC show their names): it boots in
MANUAL, disarmed, holding at the scenario's start; AUTO (or MAV_CMD_MISSION_START) while
armed flies the uploaded mission with `flightsim.fly.Flight`, starting airborne at the
start point as validation does; LOITER circles where the aircraft is, RTL circles home;
AUTO again resumes the mission towards its current waypoint. When the mission's goal is
reached, DIR/flight.csv and DIR/validation.json are written, and the aircraft circles the
goal's loiter (or returns home, as ArduPlane does at the end of a mission).
"""

from __future__ import annotations

import logging
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from flightsim.aircraft import FT
from flightsim.fly import Flight, LocalProjection, WaypointEvent
from flightsim.guidance import L1Guidance
from flightsim.path import FilletPath
from flightsim.report import reference_path, write_validation
from flightsim.route import Route, route_from_mission
from flightsim.score import score
from flightsim.settings import SimulationSpec
from flightsim.sitl.loiter import Orbit, OrbitFlight
from flightsim.sitl.missions import Sender, VehicleMissions
from mission_planner.errors import UserError
from mission_planner.link.mavlink import (
    Attitude,
    AutopilotVersion,
    Command,
    CommandAck,
    CommandResult,
    GlobalPosition,
    HomePositionReport,
    MavlinkLink,
    MissionCurrent,
    MissionItemReached,
    MissionMessage,
    MissionSetCurrent,
    Received,
    SetMode,
    StatusText,
    SysStatus,
    VehicleReport,
    VfrHud,
)
from mission_planner.link.transfer import Timing
from mission_planner.mission.model import (
    Firmware,
    HomePosition,
    MavAutopilot,
    MavCmd,
    MavType,
    Mission,
    home_item,
)
from mission_planner.planning.scenario import Scenario

log = logging.getLogger(__name__)

Outgoing = tuple[MissionMessage | VehicleReport, Sender]
BROADCAST: Sender = (0, 0)
SYSTEM_ID = 1
COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1


class PlaneMode(IntEnum):
    """ArduPlane's custom_mode numbers (HEARTBEAT.custom_mode), ardupilotmega's PLANE_MODE."""

    MANUAL = mavlink.PLANE_MODE_MANUAL
    CIRCLE = mavlink.PLANE_MODE_CIRCLE
    STABILIZE = mavlink.PLANE_MODE_STABILIZE
    FLY_BY_WIRE_A = mavlink.PLANE_MODE_FLY_BY_WIRE_A
    FLY_BY_WIRE_B = mavlink.PLANE_MODE_FLY_BY_WIRE_B
    CRUISE = mavlink.PLANE_MODE_CRUISE
    AUTO = mavlink.PLANE_MODE_AUTO
    RTL = mavlink.PLANE_MODE_RTL
    LOITER = mavlink.PLANE_MODE_LOITER
    TAKEOFF = mavlink.PLANE_MODE_TAKEOFF
    GUIDED = mavlink.PLANE_MODE_GUIDED


FLOWN_MODES = frozenset({PlaneMode.AUTO, PlaneMode.RTL, PlaneMode.LOITER})

# HEARTBEAT.base_mode bits, set as ArduPlane's GCS_MAVLINK_Plane::base_mode() does.
MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MODE_FLAG_GUIDED_ENABLED = mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
MODE_FLAG_STABILIZE_ENABLED = mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
MODE_FLAG_MANUAL_INPUT_ENABLED = mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
MODE_FLAG_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED

# param2 of COMPONENT_ARM_DISARM that disarms even in flight (a magic number in the
# MAV_CMD's description, not an enum value).
FORCE_DISARM_MAGIC = 21196

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
# What a healthy ArduPlane reports as present, enabled and healthy.
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
)

# Telemetry message ids and default wall-clock periods (SET_MESSAGE_INTERVAL changes them).
MSG_SYS_STATUS = mavlink.MAVLINK_MSG_ID_SYS_STATUS
MSG_ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
MSG_GLOBAL_POSITION_INT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
MSG_MISSION_CURRENT = mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
MSG_VFR_HUD = mavlink.MAVLINK_MSG_ID_VFR_HUD
MSG_AUTOPILOT_VERSION = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
MSG_HOME_POSITION = mavlink.MAVLINK_MSG_ID_HOME_POSITION
DEFAULT_PERIODS_S = {
    MSG_GLOBAL_POSITION_INT: 0.1,
    MSG_ATTITUDE: 0.1,
    MSG_VFR_HUD: 0.25,
    MSG_SYS_STATUS: 1.0,
    MSG_MISSION_CURRENT: 1.0,
    MSG_HOME_POSITION: 2.0,
}
DEFAULT_LOITER_RADIUS_M = 60.0  # ArduPlane's WP_LOITER_RAD
LOITER_COMMANDS: dict[int, int] = {
    MavCmd.NAV_LOITER_UNLIM: 3,  # the param holding the radius
    MavCmd.NAV_LOITER_TURNS: 3,
    MavCmd.NAV_LOITER_TIME: 3,
    MavCmd.NAV_LOITER_TO_ALT: 2,
}
MAX_BEHIND_S = 1.0  # wall seconds the simulation may lag before pacing restarts from now
STEP_BUDGET_S = 0.02  # wall time spent stepping before the link is served again


@dataclass(frozen=True, kw_only=True)
class SitlOptions:
    speedup: float = 1.0
    out_dir: Path | None = None
    timing: Timing = field(default_factory=Timing)


class SitlVehicle:
    """The vehicle's state and behaviour, as messages in and messages out.

    `handle` answers one received message; `advance` steps the simulation up to the wall
    clock and returns what that produced (items reached, status texts); `telemetry`
    returns the messages whose period is due. `serve` runs all three on a link.
    """

    def __init__(
        self,
        scenario: Scenario,
        spec: SimulationSpec,
        options: SitlOptions | None = None,
        *,
        say: Callable[[str], None] = log.info,
    ) -> None:
        if options is not None and not options.speedup > 0:
            raise UserError(
                f"expected a positive factor, found {options.speedup}", field="--speedup"
            )
        options = options or SitlOptions()
        self.scenario = scenario
        self.spec = spec
        self.options = options
        self.say = say
        frame = scenario.frame.geo
        self.home = HomePosition(
            latitude_deg=frame.latitude_deg,
            longitude_deg=frame.longitude_deg,
            altitude_m=frame.altitude_m,
        )
        start = np.asarray(scenario.start, dtype=float) * scenario.scale
        lat, lon, alt = (float(v) for v in frame.to_geodetic(start))
        self._parked = (lat, lon, alt)  # where the aircraft waits before a flight
        self.missions = VehicleMissions(home=home_item(self.home), timing=options.timing)
        self.mode = PlaneMode.MANUAL
        self.armed = False
        self.current_seq = 0
        self.reached_seq = -1  # the last MISSION_ITEM_REACHED sent
        self.flight: Flight | None = None
        self._flight_version = -1  # the mission list version being flown
        self._mission_route: Route | None = None  # the whole mission's route
        self._route_offset = 0  # flight.route index i is mission route index i + offset
        self._events: list[WaypointEvent] = []
        self._orbit: OrbitFlight | None = None
        self._resume_index: int | None = None  # where AUTO resumes after a jump in LOITER
        self._paused_at_s = 0.0  # flight time when the aircraft left the mission to circle
        self._projection: LocalProjection | None = None
        self._mission_done = False
        self._written = False
        self._stepped = False  # the flight logged at least one row
        self._lost = False  # force-disarmed in flight: the simulation stops
        self._wall_started = 0.0
        self._anchor: tuple[float, float] = (0.0, 0.0)  # (wall, sim) seconds
        self.lag_restarts = 0
        self._periods = dict(DEFAULT_PERIODS_S)
        self._due: dict[int, float] = {}
        self._boot = time.monotonic()
        self.outputs: tuple[Path, Path] | None = None

    # -- heartbeat ----------------------------------------------------------------------

    @property
    def heartbeat_state(self) -> tuple[int, int, int]:
        """(base_mode, custom_mode, system_status) for HEARTBEAT."""
        if self.mode == PlaneMode.MANUAL:
            base = MODE_FLAG_MANUAL_INPUT_ENABLED
        elif self.mode in FLOWN_MODES:
            base = MODE_FLAG_GUIDED_ENABLED | MODE_FLAG_STABILIZE_ENABLED
        else:
            base = MODE_FLAG_STABILIZE_ENABLED
        base |= MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= MODE_FLAG_SAFETY_ARMED
        state = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        return base, int(self.mode), state

    @property
    def flying(self) -> bool:
        return self.flight is not None and not self._lost

    # -- messages in --------------------------------------------------------------------

    def handle(self, received: Received, now: float) -> list[Outgoing]:
        message, sender = received.message, received.sender
        match message:
            case Command() as command:
                result, extra = self._command(command)
                return [*extra, (CommandAck(command=command.command, result=result), sender)]
            case SetMode(base_mode=base, custom_mode=custom):
                if base & MODE_FLAG_CUSTOM_MODE_ENABLED:
                    self._set_mode(custom)
                return []
            case MissionSetCurrent(seq=seq):
                self._set_current(seq)
                return [(self._mission_current(), BROADCAST)]
        before = self.missions.version
        replies: list[Outgoing] = [*self.missions.handle(message, sender, now)]
        if self.missions.version != before:
            items = len(self.missions.mission)
            self.say(f"mission: {items} items (from system {sender[0]})")
            if not self.flying:
                self.current_seq = 1 if items > 1 else 0
                self.reached_seq = -1
        return replies

    def _command(self, command: Command) -> tuple[int, list[Outgoing]]:
        p = command.params
        match command.command:
            case MavCmd.COMPONENT_ARM_DISARM:
                return self._arm(p[0] == 1.0, force=round(p[1]) == FORCE_DISARM_MAGIC), []
            case MavCmd.MISSION_START:
                if len(self.missions.mission) <= 1:
                    return CommandResult.FAILED, []
                if p[0] >= 1 and not self.flying:
                    self._set_current(round(p[0]))
                result = self._set_mode(PlaneMode.AUTO)
                if result == CommandResult.ACCEPTED:
                    self._maybe_start()  # also when already in AUTO: a new mission starts
                return result, []
            case MavCmd.DO_SET_MODE:
                if not round(p[0]) & MODE_FLAG_CUSTOM_MODE_ENABLED:
                    return CommandResult.UNSUPPORTED, []
                return self._set_mode(round(p[1])), []
            case MavCmd.DO_SET_MISSION_CURRENT:
                result = self._set_current(round(p[0]))
                return result, [(self._mission_current(), BROADCAST)]
            case MavCmd.GET_HOME_POSITION:
                return CommandResult.ACCEPTED, [(self._home_report(), BROADCAST)]
            case MavCmd.SET_MESSAGE_INTERVAL:
                return self._set_interval(round(p[0]), p[1]), []
            case MavCmd.REQUEST_MESSAGE:
                report = self._report(round(p[0]))
                if report is None:
                    return CommandResult.UNSUPPORTED, []
                return CommandResult.ACCEPTED, [(report, BROADCAST)]
            case MavCmd.REQUEST_AUTOPILOT_CAPABILITIES:
                version = AutopilotVersion(capabilities=CAPABILITIES)
                return CommandResult.ACCEPTED, [(version, BROADCAST)]
        return CommandResult.UNSUPPORTED, []

    def _arm(self, arm: bool, *, force: bool) -> int:
        if arm:
            if self._lost:
                return CommandResult.FAILED
            if not self.armed:
                self.armed = True
                self.say("armed")
                self._maybe_start()
            return CommandResult.ACCEPTED
        if self.flying and self._airborne and not force:
            return CommandResult.FAILED  # ArduPlane refuses to disarm in the air
        if self.armed:
            self.armed = False
            self.say("disarmed")
            if self.flying and self._airborne:
                self.say("force-disarmed in flight: the aircraft is lost, simulation stopped")
                self._lost = True
                self.write_outputs()
        return CommandResult.ACCEPTED

    @property
    def _airborne(self) -> bool:
        return self.flight is not None

    def _set_mode(self, custom: int) -> int:
        try:
            mode = PlaneMode(custom)
        except ValueError:
            return CommandResult.UNSUPPORTED
        if mode not in FLOWN_MODES and not (mode == PlaneMode.MANUAL and not self.flying):
            return CommandResult.UNSUPPORTED  # modes that need a pilot's sticks
        if mode == PlaneMode.AUTO and len(self.missions.mission) <= 1:
            return CommandResult.FAILED  # nothing to fly
        if self._lost:
            return CommandResult.FAILED
        if mode != self.mode:
            self.mode = mode
            self.say(f"mode {mode.name}")
            self._enter_mode()
        return CommandResult.ACCEPTED

    def _set_current(self, seq: int) -> int:
        mission = self.missions.mission
        if not 1 <= seq < len(mission):
            return CommandResult.FAILED
        if self.flying and not self._mission_done and self._flight_version == self.missions.version:
            assert self._mission_route is not None
            index = self._route_index_of(seq)
            if index is None:
                return CommandResult.FAILED  # past the last waypoint the flight knows
            self.current_seq = seq
            self.reached_seq = seq - 1
            if self.mode == PlaneMode.AUTO:
                self._orbit = None
                self._reroute(index)
            else:
                self._resume_index = index
            return CommandResult.ACCEPTED
        self.current_seq = seq
        self.reached_seq = seq - 1
        return CommandResult.ACCEPTED

    def _set_interval(self, message_id: int, interval_us: float) -> int:
        if message_id not in DEFAULT_PERIODS_S:
            return CommandResult.UNSUPPORTED
        if interval_us == 0:
            self._periods[message_id] = DEFAULT_PERIODS_S[message_id]
        elif interval_us < 0:
            self._periods[message_id] = math.inf
        else:
            self._periods[message_id] = max(interval_us / 1e6, 0.01)
        self._due.pop(message_id, None)
        return CommandResult.ACCEPTED

    # -- flying -------------------------------------------------------------------------

    def _enter_mode(self) -> None:
        if self.mode == PlaneMode.AUTO:
            self._maybe_start()
        elif self.mode == PlaneMode.LOITER and self.flying:
            x, y, z = self._position_local()
            self._circle(x, y, z, DEFAULT_LOITER_RADIUS_M)
        elif self.mode == PlaneMode.RTL and self.flying:
            self._circle(0.0, 0.0, self._position_local()[2], DEFAULT_LOITER_RADIUS_M)

    def _maybe_start(self) -> None:
        """Fly the mission when armed in AUTO: resume it, or start the uploaded one."""
        if not (self.armed and self.mode == PlaneMode.AUTO) or self._lost:
            return
        if self.flight is not None and self._flight_version == self.missions.version:
            if self._mission_done:
                self._circle_final()
            else:
                if self._orbit is not None:
                    # Time spent circling is not the mission's: its time limit moves on.
                    self.flight.time_limit_s += self.flight.time_s - self._paused_at_s
                self._orbit = None
                self._reroute(self._resume_target())
            return
        if self.flight is not None:
            self.write_outputs()  # the last mission's flight, before the new one replaces it
        self._start_flight()

    def _start_flight(self) -> None:
        mission = Mission(
            items=self.missions.mission, planned_home=self.home, firmware=Firmware.ARDUPILOT
        )
        try:
            route = route_from_mission(mission, self.scenario)
            flight = Flight(route, self.scenario, self.spec)
        except UserError as exc:
            self.say(f"cannot fly the mission: {exc}")
            self.mode = PlaneMode.LOITER if self.flying else PlaneMode.MANUAL
            return
        self.flight = flight
        self._flight_version = self.missions.version
        self._mission_route = route
        self._route_offset = 0
        self._events = []
        self._orbit = None
        self._mission_done = False
        self._written = False
        self._stepped = False
        self._resume_index = None
        pts = route.points_m
        self._projection = LocalProjection(
            self.scenario.frame.geo,
            pts[:, :2].min(axis=0) - 5000.0,
            pts[:, :2].max(axis=0) + 5000.0,
        )
        self._wall_started = time.monotonic()
        self._anchor = (self._wall_started, flight.time_s)
        self.say(f"flying the mission: {len(route.points_m) - 1} waypoints")
        self._report_events(flight.events)
        first = self._route_index_of(self.current_seq) if self.current_seq > 1 else None
        if first is not None and first > 1:
            self._reroute(first)

    def _route_index_of(self, seq: int) -> int | None:
        """The mission route's index of the first point at or after item `seq`."""
        assert self._mission_route is not None
        for index, seqs in enumerate(self._mission_route.seqs):
            if index > 0 and seqs and max(seqs) >= seq:
                return index
        return None

    def _resume_target(self) -> int:
        if self._resume_index is not None:
            index, self._resume_index = self._resume_index, None
            return index
        assert self.flight is not None
        return self.flight.next_waypoint + self._route_offset

    def _reroute(self, index: int) -> None:
        """Fly from where the aircraft is to mission route point `index`, then on.

        The Flight keeps its aircraft, controllers and log; only its route, path and
        guidance are replaced (ArduPlane likewise flies straight to the current waypoint
        when a mission resumes or jumps).
        """
        flight, whole = self.flight, self._mission_route
        assert flight is not None and whole is not None
        here = np.array(self._position_local())
        points = np.vstack([here, whole.points_m[index:]])
        route = Route(
            points_m=points,
            seqs=((), *whole.seqs[index:]),
            speeds_m_s=(whole.speeds_m_s[index], *whole.speeds_m_s[index:]),
        )
        path = FilletPath.build(points, self.scenario.vehicle.turn_radius_min_m)
        flight.route = route
        flight.path = path
        flight.guidance = L1Guidance(
            path, gains=flight.guidance.gains, max_bank_rad=flight.guidance.max_bank_rad
        )
        flight.next_waypoint = 1
        self._route_offset = index - 1

    def _circle(self, x: float, y: float, z: float, radius_m: float) -> None:
        assert self.flight is not None and self._projection is not None
        if self._orbit is None:
            self._paused_at_s = self.flight.time_s
        radius = max(abs(radius_m), self.scenario.vehicle.turn_radius_min_m)
        orbit = Orbit(
            x_m=x,
            y_m=y,
            radius_m=radius,
            altitude_m=z,
            speed_m_s=self.scenario.vehicle.cruise_speed_m_s,
            clockwise=radius_m >= 0,
        )
        self._orbit = OrbitFlight(self.flight, self._projection, orbit)

    def _circle_final(self) -> None:
        """ArduPlane at the end of a mission: circle the final loiter, else return home."""
        whole = self._mission_route
        assert whole is not None
        mission = self.missions.mission
        last = max(whole.seqs[-1]) if whole.seqs[-1] else 0
        item = mission[last] if last < len(mission) else None
        if item is not None and item.command in LOITER_COMMANDS:
            radius = item.params[LOITER_COMMANDS[item.command] - 1] or DEFAULT_LOITER_RADIUS_M
            x, y, z = (float(v) for v in whole.points_m[-1])
            self._circle(x, y, z, radius)
            return
        if self.mode != PlaneMode.RTL:
            self.mode = PlaneMode.RTL
            self.say("mode RTL (end of mission)")
        self._circle(0.0, 0.0, self._position_local()[2], DEFAULT_LOITER_RADIUS_M)

    def _position_local(self) -> tuple[float, float, float]:
        assert self.flight is not None and self._projection is not None
        s = self.flight.aircraft.state()
        x, y = self._projection(s[0], s[1])
        return x, y, s[2] * FT

    def advance(self, now: float) -> list[Outgoing]:
        """Step the simulation until it catches up with the wall clock (or the step
        budget runs out, so the link is served in time)."""
        flight = self.flight
        if flight is None or self._lost:
            return []
        out: list[Outgoing] = []
        wall0, sim0 = self._anchor
        target = sim0 + (now - wall0) * self.options.speedup
        if target - flight.time_s > MAX_BEHIND_S * self.options.speedup:
            # The machine cannot keep this pace: run as fast as it can from here on.
            self._anchor = (now, flight.time_s)
            self.lag_restarts += 1
        budget = time.monotonic() + STEP_BUDGET_S
        while flight.time_s < target and time.monotonic() < budget:
            if self.mode == PlaneMode.AUTO and self._orbit is None and not flight.done:
                out += self._report_events(flight.step())
                self._stepped = True
                if flight.done:
                    out += self._finish_mission()
            elif self._orbit is not None:
                self._orbit.step()
            else:
                break  # disarmed on the way, or a mode without guidance: nothing to step
        return out

    def _report_events(self, events: list[WaypointEvent]) -> list[Outgoing]:
        out: list[Outgoing] = []
        whole = self._mission_route
        for event in events:
            index = event.index + self._route_offset
            if event.index == 0 and self._route_offset:
                continue  # the re-route's own start is not a mission point
            self._events.append(replace(event, index=index))
            if not event.seqs:
                continue
            top = max(event.seqs)
            # Items without a position passed on the way (DO_CHANGE_SPEED...) count as
            # reached with the waypoint after them, as ArduPlane runs them in passing.
            for seq in range(self.reached_seq + 1, top + 1):
                out.append((MissionItemReached(seq=seq), BROADCAST))
            self.reached_seq = max(self.reached_seq, top)
            if whole is not None and index + 1 < len(whole.seqs) and whole.seqs[index + 1]:
                self.current_seq = min(whole.seqs[index + 1])
            else:
                self.current_seq = top
        if out:
            out.append((self._mission_current(), BROADCAST))  # progress at once, not at 1 Hz
        return out

    def _finish_mission(self) -> list[Outgoing]:
        flight = self.flight
        assert flight is not None
        self._mission_done = True
        out: list[Outgoing] = []
        if flight.completed:
            self.say(f"mission complete after {flight.time_s:.0f} s of flight")
            text = "Mission complete"
        else:
            self.say(f"mission timed out after {flight.time_s:.0f} s of flight")
            text = "Mission timed out"
        out.append((StatusText(severity=mavlink.MAV_SEVERITY_INFO, text=text), BROADCAST))
        self.write_outputs()
        self._circle_final()
        return out

    def write_outputs(self) -> tuple[Path, Path] | None:
        """DIR/flight.csv and DIR/validation.json of the mission flown so far (once per
        flight); None without a DIR or before anything was flown."""
        flight, whole = self.flight, self._mission_route
        if self.options.out_dir is None or flight is None or whole is None or self._written:
            return None
        if not self._stepped:
            return None  # nothing logged yet: nothing to score
        log = flight.log(wall_time_s=time.monotonic() - self._wall_started)
        log = replace(log, events=tuple(self._events), route=whole, path=self._whole_path())
        reference = reference_path(self.scenario, whole.points_m)
        report = score(log, reference, self.scenario, planned_waypoints_m=whole.points_m)
        self.outputs = write_validation(
            self.options.out_dir,
            log,
            report,
            scenario_file=self.scenario.source,
            reference="mission waypoints smoothed to R_min",
            source="uavplan sitl",
            speedup=self.options.speedup,
            mission_items=len(self.missions.mission),
        )
        self._written = True
        self.say(f"wrote {self.outputs[0]} and {self.outputs[1]}")
        return self.outputs

    def _whole_path(self) -> FilletPath:
        assert self._mission_route is not None
        return FilletPath.build(
            self._mission_route.points_m, self.scenario.vehicle.turn_radius_min_m
        )

    # -- messages out -------------------------------------------------------------------

    def telemetry(self, now: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        for message_id, period in self._periods.items():
            if not math.isfinite(period):
                continue
            due = self._due.get(message_id, now)
            if now >= due:
                report = self._report(message_id)
                if report is not None:
                    out.append((report, BROADCAST))
                # Keep the cadence, but never send a burst to catch up after a stall.
                self._due[message_id] = max(due + period, now)
        return out

    def next_telemetry(self) -> float:
        return min(self._due.values(), default=time.monotonic())

    def _report(self, message_id: int) -> VehicleReport | None:
        if message_id == MSG_AUTOPILOT_VERSION:
            return AutopilotVersion(capabilities=CAPABILITIES)
        if message_id == MSG_HOME_POSITION:
            return self._home_report()
        if message_id == MSG_MISSION_CURRENT:
            return self._mission_current()
        if message_id == MSG_SYS_STATUS:
            return SysStatus(
                sensors=SENSORS, load_percent=10.0, battery_voltage_v=12.6,
                battery_remaining_percent=100,
            )  # fmt: skip
        t_ms = round((time.monotonic() - self._boot) * 1000) & 0xFFFFFFFF
        if self.flight is not None:
            s = self.flight.aircraft.state()
            lat, lon, alt = s[0], s[1], s[2] * FT
            v_n, v_e, v_d = (0.0, 0.0, 0.0) if self._lost else (s[3] * FT, s[4] * FT, s[5] * FT)
            roll, pitch, yaw, p, q, r = s[6:12]
            airspeed = 0.0 if self._lost else s[12] * FT
            throttle = 0.0 if self._lost else self.flight.aircraft.throttle_position
        else:
            lat, lon, alt = self._parked
            v_n = v_e = v_d = roll = pitch = yaw = p = q = r = airspeed = throttle = 0.0
        heading = math.degrees(yaw) % 360.0
        if message_id == MSG_GLOBAL_POSITION_INT:
            return GlobalPosition(
                time_boot_ms=t_ms, latitude_deg=lat, longitude_deg=lon, altitude_m=alt,
                relative_altitude_m=alt - self.home.altitude_m, velocity_north_m_s=v_n,
                velocity_east_m_s=v_e, velocity_down_m_s=v_d, heading_deg=heading,
            )  # fmt: skip
        if message_id == MSG_ATTITUDE:
            return Attitude(
                time_boot_ms=t_ms, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw,
                roll_rate_rad_s=p, pitch_rate_rad_s=q, yaw_rate_rad_s=r,
            )  # fmt: skip
        if message_id == MSG_VFR_HUD:
            return VfrHud(
                airspeed_m_s=airspeed, groundspeed_m_s=math.hypot(v_n, v_e),
                heading_deg=heading, throttle_percent=100.0 * throttle, altitude_m=alt,
                climb_m_s=-v_d,
            )  # fmt: skip
        return None

    def _home_report(self) -> HomePositionReport:
        h = self.home
        return HomePositionReport(
            latitude_deg=h.latitude_deg, longitude_deg=h.longitude_deg, altitude_m=h.altitude_m
        )

    def _mission_current(self) -> MissionCurrent:
        total = len(self.missions.mission)
        if total <= 1:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif self.flight is None or self._flight_version != self.missions.version:
            state = mavlink.MISSION_STATE_NOT_STARTED
        elif self._mission_done:
            state = mavlink.MISSION_STATE_COMPLETE
        elif self.mode == PlaneMode.AUTO:
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_PAUSED
        return MissionCurrent(seq=self.current_seq, total=total, mission_state=state)

    # -- the loop -----------------------------------------------------------------------

    def serve(self, link: MavlinkLink, stop: threading.Event) -> None:
        """Answer `link` and fly until `stop` is set; the outputs are then written."""
        try:
            while not stop.is_set():
                now = time.monotonic()
                outgoing = self.advance(now)
                outgoing += self.telemetry(now)
                outgoing += self.missions.poll(now)
                link.heartbeat_state = self.heartbeat_state
                for message, target in outgoing:
                    link.send_to(message, target)
                step = 0.002 if self.flying and self.flight is not None else 0.02
                deadline = min(time.monotonic() + step, self.next_telemetry())
                while not stop.is_set():
                    received = link.receive_from(deadline)
                    if received is None:
                        break
                    for message, target in self.handle(received, time.monotonic()):
                        link.send_to(message, target)
                    link.heartbeat_state = self.heartbeat_state
        finally:
            self.write_outputs()


@contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT (Ctrl-C) or SIGTERM, so the vehicle stops between steps and
    keeps what it logged; the previous handlers come back afterwards."""
    stop = threading.Event()

    def handler(_signum: int, _frame: Any) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def run_sitl(
    scenario: Scenario,
    spec: SimulationSpec,
    url: str,
    options: SitlOptions,
    *,
    stop: threading.Event,
    say: Callable[[str], None] = log.info,
) -> SitlVehicle:
    """Open `url` as system 1, component 1 (a fixed-wing ArduPilot) and serve until `stop`.

    The default direction is ArduPilot SITL's: the vehicle sends to the ground station
    (`udpout:127.0.0.1:14550`), which listens there as QGroundControl and MAVProxy do."""
    vehicle = SitlVehicle(scenario, spec, options, say=say)
    with MavlinkLink(
        url,
        system_id=SYSTEM_ID,
        component_id=COMPONENT_ID,
        mav_type=MavType.FIXED_WING,
        autopilot=MavAutopilot.ARDUPILOTMEGA,
        learn_peer=True,
    ) as link:
        link.heartbeat_state = vehicle.heartbeat_state
        link.heartbeat()
        say(
            f"ready: system {SYSTEM_ID} component {COMPONENT_ID} on {link.endpoint} "
            f"({options.speedup:g}x real time)"
        )
        vehicle.serve(link, stop)
    return vehicle
