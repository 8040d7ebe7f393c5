"""The SITL vehicle: an ArduPlane-like MAVLink autopilot whose aircraft is the validation
flight's JSBSim model, on a simulated clock paced against the wall clock (`speedup` times
real time) that `time_boot_ms` and every message rate follow.

Modes are ArduPlane's custom modes (so MAVProxy and QGC show their names): it boots in
INITIALISING (no home, no mission uploads) for `boot_s` simulated seconds, then MANUAL,
disarmed, on the runway at home; it keeps missions as ArduPlane stores them (`storage`)
and flies them by its parameters (`params`, `arduplane`). AUTO (or MAV_CMD_MISSION_START)
while armed flies the uploaded mission with `flightsim.auto.AutoFlight`, the model and
set-up `uavplan validate` flies (from the runway when the mission takes off, else from
its first waypoint in the air); LOITER circles where the aircraft is, RTL circles home,
both by that model's laws; AUTO again resumes the mission towards its current command.
When the mission's ending has been flown, DIR/flight.csv and DIR/validation.json are
written, and the aircraft goes on circling it (the final loiter, or home after the RTL
ArduPlane flies at the end of a mission).
"""

from __future__ import annotations

import logging
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from flightsim.aircraft import FT
from flightsim.auto import AutoFlight, FlightSetup, flight_setup
from flightsim.autopilot import AutoMode, AutopilotParams
from flightsim.report import reference_path, write_validation
from flightsim.score import score
from flightsim.settings import SimulationSpec
from flightsim.sitl.arduplane import (
    mission_for_flight,
    scenario_params,
    speed_change_honoured,
    target_airspeed_eas,
)
from flightsim.sitl.missions import Sender, VehicleMissions
from flightsim.sitl.param_server import ParamServer
from flightsim.sitl.params import VehicleParams
from flightsim.sitl.storage import fence_total
from flightsim.sitl.telemetry import (
    Attitude,
    AutopilotVersion,
    CommandAck,
    GlobalPosition,
    HomePositionReport,
    MissionCurrent,
    MissionItemReached,
    StatusText,
    SysStatus,
    VehicleReport,
    VfrHud,
)
from mission_planner.errors import InputError, UavplanError
from mission_planner.firmware import Firmware
from mission_planner.link.mavlink import (
    Command,
    CommandResult,
    MavlinkLink,
    MissionMessage,
    MissionSetCurrent,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    Received,
    SetMode,
)
from mission_planner.link.transfer import Timing
from mission_planner.mission.model import (
    HomePosition,
    MavAutopilot,
    MavCmd,
    MavType,
    Mission,
    home_item,
)
from mission_planner.world.scenario import Scenario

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
    INITIALIZING = mavlink.PLANE_MODE_INITIALIZING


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

# Telemetry message ids and default periods in simulated seconds (SET_MESSAGE_INTERVAL
# changes them); the heartbeat too, as ArduPilot's scheduler runs on simulated time.
MSG_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
MSG_SYS_STATUS = mavlink.MAVLINK_MSG_ID_SYS_STATUS
MSG_ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
MSG_GLOBAL_POSITION_INT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
MSG_MISSION_CURRENT = mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
MSG_VFR_HUD = mavlink.MAVLINK_MSG_ID_VFR_HUD
MSG_AUTOPILOT_VERSION = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
MSG_HOME_POSITION = mavlink.MAVLINK_MSG_ID_HOME_POSITION
DEFAULT_PERIODS_S = {
    MSG_HEARTBEAT: 1.0,
    MSG_GLOBAL_POSITION_INT: 0.1,
    MSG_ATTITUDE: 0.1,
    MSG_VFR_HUD: 0.25,
    MSG_SYS_STATUS: 1.0,
    MSG_MISSION_CURRENT: 1.0,
    MSG_HOME_POSITION: 2.0,
}
BOOT_S = 3.0  # simulated seconds in INITIALISING (gyro calibration) before home is set
MAX_BEHIND_S = 1.0  # wall seconds the simulation may lag before pacing restarts from now
STEP_BUDGET_S = 0.02  # wall time spent stepping before the link is served again


@dataclass(frozen=True, kw_only=True)
class SitlOptions:
    """`boot_s`: simulated seconds in INITIALISING before the mission library and home
    are up (0: ready at once). `params`: values over the vehicle's defaults (ArduPlane's,
    with the scenario's airframe), as --param and --params give them."""

    speedup: float = 1.0
    out_dir: Path | None = None
    timing: Timing = field(default_factory=Timing)
    boot_s: float = BOOT_S
    params: Mapping[str, float] = field(default_factory=dict)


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
            raise InputError(
                f"expected a positive factor, found {options.speedup}", field="--speedup"
            )
        if options is not None and not options.boot_s >= 0:
            raise InputError(
                f"expected simulated seconds >= 0, found {options.boot_s}", field="--boot-s"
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
        # Where the aircraft waits before a flight: on the runway at home, where a mission
        # that takes off starts (one that does not starts in the air at its first waypoint).
        self._parked = (frame.latitude_deg, frame.longitude_deg, frame.altitude_m)
        # Booting: no home yet, and the mission takes no items (ArduPlane's startup_ground).
        self.missions = VehicleMissions(home=None, timing=options.timing, ready=False)
        # ArduPlane's names, types and defaults, the scenario's airframe, then the options.
        self.params = VehicleParams({**scenario_params(scenario, spec), **options.params})
        self.param_server = ParamServer(self.params)  # the PARAM_* protocol over them
        self.mode = PlaneMode.INITIALIZING
        self.armed = False
        self.current_seq = 0  # AP_Mission's current nav command (0: none yet)
        self.reached_seq = -1  # the last MISSION_ITEM_REACHED sent
        self._start_seq = 0  # where the next new flight heads first (0: the first item)
        self.flight: AutoFlight | None = None
        self._setup: FlightSetup | None = None  # validation's set-up of the flight
        # The set-up of the stored mission (by mission version), worked out meanwhile.
        self._workers = ThreadPoolExecutor(max_workers=1, thread_name_prefix="flight-setup")
        self._setup_future: tuple[int, Future[FlightSetup]] | None = None
        self._start_wanted = False  # AUTO asked for a new flight: it starts once set up
        self._flight_version = -1  # the mission list version being flown
        self._resume_index: int | None = None  # where AUTO resumes after a jump in LOITER
        self._paused_at_s = 0.0  # flight time when the aircraft left the mission to circle
        self._mission_done = False
        self._written = False
        self._stepped = False  # the flight logged at least one row
        self._lost = False  # force-disarmed in flight: the simulation stops
        self._wall_started = 0.0
        # The vehicle's clock, simulated seconds since boot: speedup x the wall time from
        # the anchor (wall, sim), and never ahead of the flight's physics.
        self.sim_s = 0.0
        self._anchor: tuple[float, float] = (time.monotonic(), 0.0)
        self._flight_offset_s = 0.0  # vehicle time = flight.time_s + this
        self.lag_restarts = 0
        self._periods = dict(DEFAULT_PERIODS_S)
        self._due: dict[int, float] = {}
        self.outputs: tuple[Path, Path] | None = None
        text = StatusText(severity=mavlink.MAV_SEVERITY_INFO, text="Ground start")
        self._pending: list[Outgoing] = [(text, BROADCAST)]  # sent with the next advance
        if options.boot_s <= 0:
            self._boot_complete()

    # -- heartbeat ----------------------------------------------------------------------

    @property
    def heartbeat_state(self) -> tuple[int, int, int]:
        """(base_mode, custom_mode, system_status) for HEARTBEAT, as ArduPlane's
        GCS_MAVLINK_Plane::base_mode() and vehicle_system_status() give them: CALIBRATING
        while INITIALISING, ACTIVE only while flying (is_flying), else STANDBY."""
        if self.mode == PlaneMode.INITIALIZING:
            return MODE_FLAG_CUSTOM_MODE_ENABLED, int(self.mode), mavlink.MAV_STATE_CALIBRATING
        if self.mode == PlaneMode.MANUAL:
            base = MODE_FLAG_MANUAL_INPUT_ENABLED
        elif self.mode in FLOWN_MODES:
            base = MODE_FLAG_GUIDED_ENABLED | MODE_FLAG_STABILIZE_ENABLED
        else:
            base = MODE_FLAG_STABILIZE_ENABLED
        base |= MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= MODE_FLAG_SAFETY_ARMED
        state = mavlink.MAV_STATE_ACTIVE if self._airborne else mavlink.MAV_STATE_STANDBY
        return base, int(self.mode), state

    @property
    def booting(self) -> bool:
        return self.mode == PlaneMode.INITIALIZING

    def _boot_complete(self) -> None:
        """The end of startup_ground: mission.init() (uploads now fit), the initial mode
        (INITIAL_MODE), and home set at the scenario's frame origin, as if GPS had a fix."""
        self.missions.ready = True
        self.missions.set_home(home_item(self.home))
        initial = round(self.params.value("INITIAL_MODE"))
        self.mode = PlaneMode.MANUAL
        if initial in FLOWN_MODES and initial != PlaneMode.AUTO:
            self.mode = PlaneMode(initial)
        self._sync_mission_params()
        text = StatusText(severity=mavlink.MAV_SEVERITY_INFO, text="ArduPilot Ready")
        self._pending.append((text, BROADCAST))
        self.say(
            f"ready: booted in {self.sim_s:.1f} s (simulated), home set, mode {self.mode.name}"
        )

    def _sync_mission_params(self) -> None:
        """MIS_TOTAL (items, home included) and FENCE_TOTAL, as AP_Mission and
        AC_PolyFence_loader keep them up to date."""
        self.params.set("MIS_TOTAL", len(self.missions.mission))
        self.params.set("FENCE_TOTAL", fence_total(self.missions.fence))

    @property
    def flying(self) -> bool:
        return self.flight is not None and not self._lost

    @property
    def _running(self) -> bool:
        """AP_Mission's MISSION_RUNNING: this mission flown in AUTO, not yet complete
        (ModeAuto's exit stops it; LOITER and RTL leave it stopped)."""
        return (
            self.flying
            and self.mode == PlaneMode.AUTO
            and self._flight_version == self.missions.version
            and not self._mission_done
        )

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
            case ParamRequestRead() | ParamRequestList() | ParamSet():
                return [*self.param_server.handle(message, sender, now)]
        before, fence = self.missions.version, self.missions.fence
        self.missions.running = self._running
        replies: list[Outgoing] = [*self.missions.handle(message, sender, now)]
        if self.missions.version != before:
            items = len(self.missions.mission)
            self.say(f"mission: {items} items (from system {sender[0]})")
            if items > 1:
                self._prepare()
            self._start_seq = 0
            if not self.flying:
                self.current_seq = 0  # AP_Mission has no current command until started
                self.reached_seq = -1
        if self.missions.version != before or self.missions.fence is not fence:
            self._sync_mission_params()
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
            if self._lost or self.booting:
                return CommandResult.FAILED  # the arming checks fail while initialising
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
            elif self.flight is not None:  # on the runway: the flight stops where it is
                self.write_outputs()
                s = self.flight.aircraft.state()
                self._parked = (s.latitude_deg, s.longitude_deg, s.altitude_ft * FT)
                self.flight = None
        return CommandResult.ACCEPTED

    @property
    def _airborne(self) -> bool:
        """ArduPlane's is_flying: off the runway (a mission flown from the air is)."""
        return self.flight is not None and not self._lost and self.flight.airborne

    def _set_mode(self, custom: int) -> int:
        try:
            mode = PlaneMode(custom)
        except ValueError:
            return CommandResult.UNSUPPORTED
        if mode not in FLOWN_MODES and not (mode == PlaneMode.MANUAL and not self.flying):
            return CommandResult.UNSUPPORTED  # modes that need a pilot's sticks
        if mode == PlaneMode.AUTO and len(self.missions.mission) <= 1:
            return CommandResult.FAILED  # nothing to fly
        if self._lost or self.booting:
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
        flight = self.flight
        if (
            flight is not None
            and not self._mission_done
            and self._flight_version == self.missions.version
        ):
            index = self._command_index_of(flight, seq)
            if index is None:
                return CommandResult.FAILED  # past the last command the flight knows
            self.current_seq = seq
            self.reached_seq = seq - 1
            if self.mode == PlaneMode.AUTO:
                self._resume(index)
            else:
                self._resume_index = index
            return CommandResult.ACCEPTED
        self.current_seq = seq
        self.reached_seq = seq - 1
        self._start_seq = seq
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
    # The flight is `flightsim.auto.AutoFlight`, the model validation flies, set up as
    # validation sets it up; the modes are its navigation's (AutoMode: loiter_here,
    # return_to_launch, resume): one loiter law, one RTL law.

    def _enter_mode(self) -> None:
        flight = self.flight
        if self.mode == PlaneMode.AUTO:
            self._maybe_start()
        elif self.mode in (PlaneMode.LOITER, PlaneMode.RTL) and flight is not None and self.flying:
            auto = flight.auto
            assert isinstance(auto, AutoMode)
            if auto.mode_target is None:
                self._paused_at_s = flight.time_s
            if self.mode == PlaneMode.LOITER:
                auto.loiter_here(flight.position_m())
            else:
                auto.return_to_launch(flight.position_m())

    def _maybe_start(self) -> None:
        """Fly the mission when armed in AUTO: resume it, or start the uploaded one once
        its set-up is ready (`_start_when_ready`)."""
        if not (self.armed and self.mode == PlaneMode.AUTO) or self._lost:
            return
        if self.flight is not None and self._flight_version == self.missions.version:
            index, self._resume_index = self._resume_index, None
            self._resume(index)
            return
        self._start_wanted = True
        if self._setup_future is None or self._setup_future[0] != self.missions.version:
            self._prepare()

    def _mission_for_flight(self) -> tuple[Mission, SimulationSpec]:
        """The stored mission as ArduPlane will hold it (DO_CHANGE_SPEED within
        AIRSPEED_MIN..MAX as EAS, the others kept as no airspeed), and the spec flown."""
        items = mission_for_flight(self.missions.mission, self.params.snapshot())
        mission = Mission(items=items, planned_home=self.home, firmware=Firmware.ARDUPILOT)
        return mission, self.spec.model_copy(update={"guidance": "arduplane"})

    def _prepare(self) -> None:
        """Validation's set-up of the mission just stored (`flight_setup`: choosing its
        runway heading takes seconds), in a worker thread so that the link is served
        meanwhile."""
        mission, spec = self._mission_for_flight()
        future = self._workers.submit(flight_setup, mission, self.scenario, spec)
        self._setup_future = (self.missions.version, future)

    def _start_when_ready(self) -> None:
        """Start the flight AUTO asked for once its set-up is ready (the aircraft flies
        on as it was meanwhile)."""
        if self._setup_future is None or self._setup_future[0] != self.missions.version:
            self._prepare()
        assert self._setup_future is not None
        future = self._setup_future[1]
        if not future.done():
            return
        self._start_wanted = False
        if not (self.armed and self.mode == PlaneMode.AUTO) or self._lost:
            return  # the operator changed their mind meanwhile
        try:
            setup = future.result()
        except UavplanError as exc:
            self._cannot_fly(exc)
            return
        if self.flight is not None:
            self.write_outputs()  # the last mission's flight, before the new one replaces it
        self._start_flight(setup)

    def _cannot_fly(self, exc: UavplanError) -> None:
        self.say(f"cannot fly the mission: {exc}")
        self.mode = PlaneMode.LOITER if self.flying else PlaneMode.MANUAL
        if self.flight is not None and self.flying:
            auto = self.flight.auto
            assert isinstance(auto, AutoMode)
            auto.loiter_here(self.flight.position_m())

    def _resume(self, index: int | None) -> None:
        """Back to the mission (its current command, or command `index`) from here."""
        flight = self.flight
        assert flight is not None
        auto = flight.auto
        if auto.mode_target is not None:
            # Time spent circling is not the mission's: its time limit moves on.
            flight.time_limit_s += flight.time_s - self._paused_at_s
        auto.resume(flight.position_m(), index)

    def _start_flight(self, setup: FlightSetup) -> None:
        """A new flight of the stored mission, by validation's model and set-up, with the
        vehicle's parameters (AIRSPEED_CRUISE where the mission sets no airspeed)."""
        params = self.params.snapshot()
        mission, spec = self._mission_for_flight()
        target, self._start_seq = self._start_seq, 0  # DO_SET_MISSION_CURRENT's, if any
        try:
            flight = AutoFlight(
                mission,
                self.scenario,
                spec,
                runway_heading_deg=setup.runway_heading_deg,
                course_error_deg=setup.course_error_deg,
                params=AutopilotParams.of(params),
                airframe=setup.airframe,
                cruise_eas_m_s=target_airspeed_eas(params["AIRSPEED_CRUISE"], params),
                run_on=True,
            )
        except UavplanError as exc:
            self._cannot_fly(exc)
            return
        self._setup = setup
        self.flight = flight
        self._flight_version = self.missions.version
        self._mission_done = False
        self._written = False
        self._stepped = False
        self._resume_index = None
        self._wall_started = time.monotonic()
        self._flight_offset_s = self.sim_s - flight.time_s
        self.reached_seq = target - 1 if target > 1 else -1
        commands = flight.plan.commands
        # The flight's time 0 on the vehicle's clock (time_boot_ms), to the microsecond.
        self.say(
            f"flying the mission from {self._flight_offset_s:.6f} s (simulated): "
            f"{len(commands)} navigation commands"
        )
        first = self._command_index_of(flight, target) if target > 1 else None
        if first is not None and first > 0:
            self.current_seq = target
            flight.auto.resume(flight.position_m(), first)
            return
        self._pending += self._reached_up_to(commands[0].seq)
        self.current_seq = commands[0].seq

    @staticmethod
    def _command_index_of(flight: AutoFlight, seq: int) -> int | None:
        """The index of the flight's first navigation command at or after item `seq`."""
        for index, command in enumerate(flight.plan.commands):
            if command.seq >= seq:
                return index
        return None

    def _reached(self, seq: int) -> list[Outgoing]:
        """MISSION_ITEM_REACHED for `seq` (verify_command_callback), after the status text
        ArduPlane's do_change_speed sends when it takes a DO_CHANGE_SPEED."""
        out: list[Outgoing] = []
        mission = self.missions.mission
        ours = self._flight_version == self.missions.version and seq < len(mission)
        item = mission[seq] if ours else None
        params = self.params.snapshot()
        if item is not None and speed_change_honoured(item, params) and item.param2 > 0:
            text = f"Set airspeed {math.trunc(item.param2)} m/s"
            out.append((StatusText(severity=mavlink.MAV_SEVERITY_INFO, text=text), BROADCAST))
        out.append((MissionItemReached(seq=seq), BROADCAST))
        return out

    def _reached_up_to(self, stop: int) -> list[Outgoing]:
        """Every item after the last one reached and before `stop`, reached now."""
        out: list[Outgoing] = []
        for seq in range(max(self.reached_seq + 1, 1), stop):
            out += self._reached(seq)
        self.reached_seq = max(self.reached_seq, stop - 1)
        return out

    def _report_reached(self, flight: AutoFlight, seqs: tuple[int, ...]) -> list[Outgoing]:
        """MISSION_ITEM_REACHED as AP_Mission runs the mission: a navigation command when
        the model reaches it, then the DO_ items after it, which start with the next
        navigation command and are done at once; the current command (MISSION_CURRENT's
        seq) is that next one."""
        out: list[Outgoing] = []
        for seq in seqs:
            out += self._reached_up_to(seq + 1)
            following = next((c.seq for c in flight.plan.commands if c.seq > seq), None)
            if following is not None:
                out += self._reached_up_to(following)
                self.current_seq = following
            else:
                self.current_seq = seq
        return out

    def _end_of_mission_rtl(self, flight: AutoFlight) -> None:
        """ArduPlane's exit_mission_callback: RTL once the last command is done (the
        model flies it); the vehicle's mode says so."""
        auto = flight.auto
        if self.mode != PlaneMode.AUTO or auto.ending_kind != "rtl" or auto.mode_target:
            return
        self.mode = PlaneMode.RTL
        self.say("mode RTL (end of mission)")

    def _finish_mission(self, flight: AutoFlight) -> list[Outgoing]:
        self._mission_done = True
        if flight.crash is not None:
            self.say(flight.crash.describe())
            text = "Crashed"
        elif flight.completed:
            self.say(f"mission complete after {flight.time_s:.0f} s of flight")
            text = "Mission complete"
        else:
            self.say(f"mission timed out after {flight.time_s:.0f} s of flight")
            text = "Mission timed out"
        self.write_outputs()
        return [(StatusText(severity=mavlink.MAV_SEVERITY_INFO, text=text), BROADCAST)]

    def write_outputs(self) -> tuple[Path, Path] | None:
        """DIR/flight.csv and DIR/validation.json of the mission flown so far (once per
        flight; scored as validation scores it); None without a DIR or before anything
        was flown."""
        flight = self.flight
        if self.options.out_dir is None or flight is None or self._written:
            return None
        if not self._stepped:
            return None  # nothing logged yet: nothing to score
        log = flight.log(wall_time_s=time.monotonic() - self._wall_started)
        planned = flight.route.points_m
        climb = self._setup.climb_out_m if self._setup is not None else None
        report = score(
            log,
            reference_path(self.scenario, planned),
            self.scenario,
            planned_waypoints_m=planned,
            climb_out_m=climb if climb is not None and len(climb) >= 2 else None,
        )
        self.outputs = write_validation(
            self.options.out_dir,
            log,
            report,
            field="--out",
            scenario_file=self.scenario.source,
            reference="mission waypoints smoothed to R_min",
            source="uavplan sitl",
            speedup=self.options.speedup,
            mission_items=len(self.missions.mission),
        )
        self._written = True
        self.say(f"wrote {self.outputs[0]} and {self.outputs[1]}")
        return self.outputs

    def _position_local(self) -> tuple[float, float, float]:
        assert self.flight is not None
        return self.flight.position_m()

    def advance(self, now: float) -> list[Outgoing]:
        """Move the vehicle's clock to the wall clock (`speedup` x the wall time), stepping
        the flight there (until the step budget runs out, so the link is served in time);
        what that produced: items reached, status texts. While flying the clock is the
        flight's: telemetry carries the time of the state it reports."""
        if self._start_wanted:
            self._start_when_ready()
        out, self._pending = self._pending, []
        speedup = self.options.speedup
        wall0, sim0 = self._anchor
        target = sim0 + (now - wall0) * speedup
        if target - self.sim_s > MAX_BEHIND_S * speedup:
            # The machine cannot keep this pace: run as fast as it can from here on.
            self._anchor = (now, self.sim_s)
            self.lag_restarts += 1
            target = self.sim_s
        flight = self.flight
        if flight is None or not self._steppable:
            if flight is not None:
                self._flight_offset_s = target - flight.time_s  # the flight is frozen
            self.sim_s = max(self.sim_s, target)
        else:
            out += self._fly_until(flight, target)
        if self.booting and self.sim_s >= self.options.boot_s:
            self._boot_complete()
            out, self._pending = out + self._pending, []
        return out

    def _fly_until(self, flight: AutoFlight, target: float) -> list[Outgoing]:
        """Step the flight towards the vehicle time `target`: at least one step, and no
        further than the next telemetry due (lockstep: each message is sent at its own
        simulated time, however slowly the machine steps) or the step budget (wall time,
        so the link is served in time); what the steps produced."""
        out: list[Outgoing] = []
        self._live_params(flight)
        budget = time.monotonic() + STEP_BUDGET_S
        due = min(self._due.values(), default=math.inf)
        while flight.time_s + self._flight_offset_s < target and time.monotonic() < budget:
            if not self._steppable:
                self._flight_offset_s = target - flight.time_s
                break  # crashed: nothing to step
            was_done = flight.done
            reached = flight.step()
            if self._flight_version == self.missions.version:
                # Items reached of a mission since replaced are no longer the vehicle's.
                out += self._report_reached(flight, reached)
            self._end_of_mission_rtl(flight)
            self._stepped = True
            if flight.done and not was_done:
                out += self._finish_mission(flight)
            if flight.time_s + self._flight_offset_s >= due:
                break
        self.sim_s = max(self.sim_s, flight.time_s + self._flight_offset_s)
        return out

    @property
    def _steppable(self) -> bool:
        flight = self.flight
        return flight is not None and not self._lost and flight.crash is None

    def _live_params(self, flight: AutoFlight) -> None:
        """Parameters a ground station changes in flight act at once, as in ArduPlane."""
        params = AutopilotParams.of(self.params.snapshot())
        if params != flight.params:
            flight.set_params(params)

    # -- messages out -------------------------------------------------------------------

    def telemetry(self, _now: float | None = None) -> list[Outgoing]:
        """The messages due on the vehicle's clock (simulated time, as ArduPilot's
        scheduler: with --speedup K they come K times as often in wall time)."""
        out: list[Outgoing] = []
        for message_id in self._periods:
            if message_id != MSG_HEARTBEAT and self._is_due(message_id):
                report = self._report(message_id)
                if report is not None:
                    out.append((report, BROADCAST))
        return out

    def heartbeat_due(self) -> bool:
        """Whether the 1 Hz (simulated) heartbeat is due; it then counts as sent."""
        return self._is_due(MSG_HEARTBEAT)

    def _is_due(self, message_id: int) -> bool:
        period = self._periods[message_id]
        if not math.isfinite(period):
            return False
        now = self.sim_s
        due = self._due.get(message_id, now)
        if now < due:
            return False
        # Keep the cadence, but never send a burst to catch up after a stall.
        self._due[message_id] = max(due + period, now)
        return True

    def next_telemetry(self) -> float:
        """The wall-clock time of the next message due."""
        due = min(self._due.values(), default=self.sim_s)
        wall0, sim0 = self._anchor
        return wall0 + (due - sim0) / self.options.speedup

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
        t_ms = round(self.sim_s * 1000) & 0xFFFFFFFF  # time_boot_ms: simulated time
        if self.flight is not None:
            s = self.flight.aircraft.state()
            lat, lon, alt = s.latitude_deg, s.longitude_deg, s.altitude_ft * FT
            v_n, v_e, v_d = (
                (0.0, 0.0, 0.0)
                if self._lost
                else (s.v_north_fps * FT, s.v_east_fps * FT, s.v_down_fps * FT)
            )
            roll, pitch, yaw = s.roll_rad, s.pitch_rad, s.yaw_rad
            p, q, r = s.p_rad_s, s.q_rad_s, s.r_rad_s
            airspeed = 0.0 if self._lost else s.airspeed_fps * FT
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
        """GCS_MAVLINK::send_mission_current: the current nav command's seq, `total`
        without home, and mission_state from AP_Mission's state: NO_MISSION without
        items, ACTIVE while running, COMPLETE once done, else NOT_STARTED (stopped,
        which is also what LOITER and RTL leave a mission in mid-flight)."""
        count = len(self.missions.mission)
        ours = self.flight is not None and self._flight_version == self.missions.version
        if count <= 1:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif ours and self._mission_done:
            state = mavlink.MISSION_STATE_COMPLETE
        elif self._running:
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_NOT_STARTED
        return MissionCurrent(seq=self.current_seq, total=max(count - 1, 0), mission_state=state)

    # -- the loop -----------------------------------------------------------------------

    def serve(self, link: MavlinkLink, stop: threading.Event) -> None:
        """Answer `link` and fly until `stop` is set; the outputs are then written."""
        try:
            while not stop.is_set():
                now = time.monotonic()
                outgoing = self.advance(now)
                outgoing += self.telemetry(now)
                outgoing += self.missions.poll(now)
                outgoing += self.param_server.poll(now)  # a parameter list being streamed
                link.heartbeat_state = self.heartbeat_state
                if self.heartbeat_due():
                    link.heartbeat()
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
            self._workers.shutdown(wait=False, cancel_futures=True)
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
            f"link up: system {SYSTEM_ID} component {COMPONENT_ID} on {link.endpoint} "
            f"({options.speedup:g}x real time), booting for {options.boot_s:g} s simulated"
        )
        vehicle.serve(link, stop)
    return vehicle
