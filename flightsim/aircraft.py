"""The JSBSim aircraft: load, trim airborne in the wind, step, read state, take commands.

Property nodes are looked up once and read through their bound getters, since string
lookups would dominate a step. JSBSim writes to the C stdout; loading and trimming run
with file descriptors 1 and 2 pointed at /dev/null so a validation prints only our output.

The piston engines' mixture is leaned for the start altitude: full rich floods them higher
up (measured: the c172p's and the J3Cub's engines stop at 2500 m AMSL with mixture 1.0, and
trim fails).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, NamedTuple

import jsbsim

from flightsim.models import AIRCRAFT_DIR
from mission_planner.errors import FlightError

FT = 0.3048
KT = 0.514444

# MIL-F-8785C intensities as JSBSim documents them (FGWinds.h): wind at 20 ft in ft/s and
# the probability-of-exceedance index.
TURBULENCE_LEVELS = {"light": (25.0, 3), "moderate": (50.0, 4), "severe": (75.0, 6)}
TURBULENCE_TYPES = {"none": 0, "milspec": 3, "tustin": 4}  # FGWinds::tType


class AircraftState(NamedTuple):
    """One read of the aircraft's state, in JSBSim's units (`JSBSimAircraft.state`)."""

    latitude_deg: float  # geodetic
    longitude_deg: float
    altitude_ft: float  # above mean sea level
    v_north_fps: float  # over the ground
    v_east_fps: float
    v_down_fps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float  # true heading, clockwise from north
    p_rad_s: float  # body roll rate
    q_rad_s: float  # body pitch rate
    r_rad_s: float  # body yaw rate
    airspeed_fps: float  # true airspeed
    alpha_rad: float


# The JSBSim property read into each field of AircraftState.
STATE_PROPERTIES = {
    "latitude_deg": "position/lat-geod-deg",
    "longitude_deg": "position/long-gc-deg",
    "altitude_ft": "position/h-sl-ft",
    "v_north_fps": "velocities/v-north-fps",
    "v_east_fps": "velocities/v-east-fps",
    "v_down_fps": "velocities/v-down-fps",
    "roll_rad": "attitude/phi-rad",
    "pitch_rad": "attitude/theta-rad",
    "yaw_rad": "attitude/psi-rad",
    "p_rad_s": "velocities/p-rad_sec",
    "q_rad_s": "velocities/q-rad_sec",
    "r_rad_s": "velocities/r-rad_sec",
    "airspeed_fps": "velocities/vt-fps",
    "alpha_rad": "aero/alpha-rad",
}
assert tuple(STATE_PROPERTIES) == AircraftState._fields  # read in the fields' order

COMMAND_PROPERTIES = (
    "fcs/aileron-cmd-norm",
    "fcs/elevator-cmd-norm",
    "fcs/rudder-cmd-norm",
    "fcs/throttle-cmd-norm",
)


class TrimError(FlightError):
    """JSBSim could not trim the aircraft for the requested start."""


SEA_LEVEL_DENSITY_SLUG_FT3 = 0.0023769  # ISA
SPIN_UP_THROTTLE = 0.3  # about the UAV airframes' cruise throttle
SPIN_UP_S = 0.5


def leaned_mixture(density_ratio: float) -> float:
    """The mixture for the air's density (sigma = rho / rho_0): a little richer than the
    density ratio, so the fuel follows the air. Measured with the c172p and the J3Cub at
    28 m/s: 0.8 to 1.0 trim at 1500 m (sigma 0.86), 0.7 to 0.9 at 2500 m (0.78), 0.6 to 0.8
    at 3500 m (0.71); the least throttle near sigma + 0.05."""
    return min(1.0, max(0.5, density_ratio + 0.05))


_LIBC = ctypes.CDLL(None)


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence JSBSim's C++ output (it bypasses sys.stdout)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        # C++ streams buffer: flush them into /dev/null before stdout comes back.
        _LIBC.fflush(None)
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


@dataclass(frozen=True, kw_only=True)
class Trim:
    throttle: float
    elevator: float
    aileron: float
    rudder: float
    alpha_rad: float
    pitch_rad: float


def _load(fdm: Any, model: str) -> bool:
    """Load `model`: one of this repository's (flightsim/models/aircraft/<model>, its
    motor and propeller in Engines/ beside it), else one of JSBSim's bundled aircraft."""
    if (AIRCRAFT_DIR / model / f"{model}.xml").is_file():
        return bool(
            fdm.load_model_with_paths(
                model, str(AIRCRAFT_DIR), str(AIRCRAFT_DIR / model / "Engines"), "systems"
            )
        )
    return bool(fdm.load_model(model))


class JSBSimAircraft:
    def __init__(self, *, model: str = "c172p", fdm_rate_hz: float = 120.0) -> None:
        jsbsim.FGJSBBase().debug_lvl = 0
        with _quiet():
            fdm = jsbsim.FGFDMExec(None)
            fdm.set_debug_level(0)
            if not _load(fdm, model):
                raise FlightError(f"JSBSim cannot load aircraft model {model!r}")
        fdm.set_dt(1.0 / fdm_rate_hz)
        self.fdm = fdm
        self.model = model
        self.dt_s = 1.0 / fdm_rate_hz
        manager = fdm.get_property_manager()

        def node(name: str) -> Any:
            found = manager.get_node(name)
            if found is None:
                raise FlightError(f"JSBSim model {model!r} has no property {name!r}")
            return found

        self._getters = [node(p).get_double_value for p in STATE_PROPERTIES.values()]
        self._setters = [node(p).set_double_value for p in COMMAND_PROPERTIES]
        self._throttle_pos = node("fcs/throttle-pos-norm").get_double_value
        self._h_agl_ft = node("position/h-agl-ft").get_double_value
        self._terrain_ft = node("position/terrain-elevation-asl-ft").set_double_value
        steering = manager.get_node("fcs/steer-cmd-norm")  # not every model steers
        self._steer = steering.set_double_value if steering is not None else lambda _: None
        self._run = fdm.run

    def start(
        self,
        *,
        latitude_deg: float,
        longitude_deg: float,
        altitude_m: float,
        course_deg: float,
        airspeed_m_s: float,
        wind_speed_m_s: float = 0.0,
        wind_from_deg: float = 0.0,
        turbulence: str = "none",
        turbulence_model: str = "milspec",
        seed: int = 1,
    ) -> Trim:
        """Trimmed straight and level on `course_deg` over the ground, engine running."""
        fdm = self.fdm
        # Wind vector (where the air goes), north and east.
        to = math.radians(wind_from_deg + 180.0)
        wind_n, wind_e = wind_speed_m_s * math.cos(to), wind_speed_m_s * math.sin(to)
        course = math.radians(course_deg)
        cross = -wind_n * math.sin(course) + wind_e * math.cos(course)
        if abs(cross) >= 0.9 * airspeed_m_s:
            raise TrimError(
                f"a {wind_speed_m_s:g} m/s wind is too strong for {airspeed_m_s:g} m/s airspeed"
            )
        heading = course - math.asin(cross / airspeed_m_s)  # crab into the wind
        fdm["simulation/randomseed"] = seed
        fdm["ic/lat-geod-deg"] = latitude_deg
        fdm["ic/long-gc-deg"] = longitude_deg
        fdm["ic/h-sl-ft"] = altitude_m / FT
        fdm["ic/psi-true-deg"] = math.degrees(heading) % 360.0
        fdm["ic/vt-fps"] = airspeed_m_s / FT
        fdm["ic/gamma-deg"] = 0.0
        fdm["ic/phi-deg"] = 0.0
        with _quiet():
            fdm.run_ic()
            self._start_engine()
            try:
                fdm.do_trim(1)  # tFull: all six axes, airborne
            except jsbsim.TrimFailureError:
                raise TrimError(
                    f"JSBSim cannot trim the {self.model} at {airspeed_m_s:g} m/s and "
                    f"{altitude_m:.0f} m AMSL (check vehicle.cruise_speed_m_s and the start "
                    "altitude)"
                ) from None
        trim = self._trimmed()
        if wind_speed_m_s > 0.0:
            self._restart_in_wind(heading, wind_speed_m_s, to, wind_n, wind_e)
        self._set_turbulence(turbulence, turbulence_model)
        # One step so derived values (airspeed, alpha) reflect the wind just set.
        fdm.run()
        return trim

    def _trimmed(self) -> Trim:
        """The controls and attitude JSBSim's trim just found."""
        fdm = self.fdm
        return Trim(
            throttle=fdm["fcs/throttle-cmd-norm"],
            elevator=fdm["fcs/elevator-cmd-norm"],
            aileron=fdm["fcs/aileron-cmd-norm"],
            rudder=fdm["fcs/rudder-cmd-norm"],
            alpha_rad=fdm["aero/alpha-rad"],
            pitch_rad=fdm["attitude/theta-rad"],
        )

    def _restart_in_wind(
        self, heading_rad: float, speed_m_s: float, towards_rad: float, wind_n: float, wind_e: float
    ) -> None:
        """Trimmed in still air at the crab heading; restart with the wind (north and east
        components `wind_n`, `wind_e`, m/s) added to the ground velocity so the air sees
        exactly the trimmed state, the wind blowing and the trimmed controls kept.
        (JSBSim's own IC wind leaves a sideslip for the trim to fight.)"""
        fdm = self.fdm
        state = {
            p: fdm[p]
            for p in (
                "attitude/phi-deg",
                "attitude/theta-deg",
                "velocities/v-north-fps",
                "velocities/v-east-fps",
                "velocities/v-down-fps",
            )
        }
        controls = {p: fdm[p] for p in (*COMMAND_PROPERTIES, "fcs/pitch-trim-cmd-norm")}
        fdm["ic/phi-deg"] = state["attitude/phi-deg"]
        fdm["ic/theta-deg"] = state["attitude/theta-deg"]
        fdm["ic/psi-true-deg"] = math.degrees(heading_rad) % 360.0
        fdm["ic/vn-fps"] = state["velocities/v-north-fps"] + wind_n / FT
        fdm["ic/ve-fps"] = state["velocities/v-east-fps"] + wind_e / FT
        fdm["ic/vd-fps"] = state["velocities/v-down-fps"]
        with _quiet():
            fdm.run_ic()
        self._set_wind(speed_m_s, towards_rad)
        for name, value in controls.items():
            fdm[name] = value

    def _start_engine(self) -> None:
        """Engines running, mixture leaned for the air at the initial condition (run_ic
        done)."""
        fdm = self.fdm
        fdm["propulsion/set-running"] = -1
        sigma = fdm["atmosphere/rho-slugs_ft3"] / SEA_LEVEL_DENSITY_SLUG_FT3
        fdm["fcs/mixture-cmd-norm"] = leaned_mixture(sigma)
        if fdm["propulsion/engine/propeller-rpm"] < 1.0:
            self._spin_up()

    def _spin_up(self) -> None:
        """Spin a propeller at rest (an electric motor's: JSBSim starts it at 0 rpm) up at
        part throttle, then put the aircraft back at its initial condition. JSBSim's trim
        marches the propeller in 0.5 s steps, and from rest the first step's torque (the
        power over an angular speed of at most 1 rad/s) throws it to 10^5 rpm: the trim
        fails. The engine at 0 rpm is also what a piston engine never is once started."""
        fdm = self.fdm
        throttle, sense = fdm["fcs/throttle-cmd-norm"], fdm["propulsion/engine/propeller-sense"]
        # The reaction torque is the power over max(0.01 rad/s, the angular speed): from
        # rest it would roll the airframe at 10^4 rad/s^2. Spun up without it.
        fdm["propulsion/engine/propeller-sense"] = 0.0
        fdm["fcs/throttle-cmd-norm"] = SPIN_UP_THROTTLE
        for _ in range(round(SPIN_UP_S / fdm.get_delta_t())):
            fdm.run()
        fdm["fcs/throttle-cmd-norm"] = throttle
        fdm["propulsion/engine/propeller-sense"] = sense
        fdm.run_ic()

    def trims(
        self,
        *,
        altitude_m: float,
        airspeed_m_s: float,
        gamma_deg: float = 0.0,
        bank_deg: float = 0.0,
        latitude_deg: float = 0.0,
        longitude_deg: float = 0.0,
    ) -> Trim | None:
        """JSBSim's trim in still air, engine started as `start` starts it: straight on a
        flight-path angle `gamma_deg` (full trim, throttle free), or a steady level turn at
        `bank_deg` (turn trim). None when it fails: JSBSim finds no controls within their
        travel (throttle 0..1 included) that hold it. For the envelope's probes."""
        fdm = self.fdm
        fdm["ic/lat-geod-deg"] = latitude_deg
        fdm["ic/long-gc-deg"] = longitude_deg
        fdm["ic/h-sl-ft"] = altitude_m / FT
        fdm["ic/psi-true-deg"] = 0.0
        fdm["ic/vt-fps"] = airspeed_m_s / FT
        fdm["ic/gamma-deg"] = gamma_deg
        fdm["ic/phi-deg"] = bank_deg
        with _quiet():
            fdm.run_ic()
            self._start_engine()
            try:
                fdm.do_trim(5 if bank_deg else 1)  # tTurn, tFull
            except jsbsim.TrimFailureError:
                return None
        return self._trimmed()

    def start_on_ground(
        self,
        *,
        latitude_deg: float,
        longitude_deg: float,
        ground_m: float,
        heading_deg: float,
        wind_speed_m_s: float = 0.0,
        wind_from_deg: float = 0.0,
        turbulence: str = "none",
        turbulence_model: str = "milspec",
        seed: int = 1,
    ) -> Trim:
        """At rest on its wheels at `ground_m` AMSL, pointing `heading_deg`, engine running
        (the armed vehicle on the runway); JSBSim's ground is put at `ground_m`."""
        fdm = self.fdm
        fdm["simulation/randomseed"] = seed
        fdm["ic/lat-geod-deg"] = latitude_deg
        fdm["ic/long-gc-deg"] = longitude_deg
        fdm["ic/terrain-elevation-ft"] = ground_m / FT
        fdm["ic/h-agl-ft"] = 0.0
        fdm["ic/psi-true-deg"] = heading_deg % 360.0
        fdm["ic/vt-fps"] = 0.0
        with _quiet():
            fdm.run_ic()
            self._start_engine()
            # tGround settles it on the gear; if it fails, the first steps settle it.
            with contextlib.suppress(jsbsim.TrimFailureError):
                fdm.do_trim(2)
        if wind_speed_m_s > 0.0:
            self._set_wind(wind_speed_m_s, math.radians(wind_from_deg + 180.0))
        self._set_turbulence(turbulence, turbulence_model)
        fdm.run()
        return Trim(
            throttle=0.0,
            elevator=fdm["fcs/elevator-cmd-norm"],
            aileron=0.0,
            rudder=0.0,
            alpha_rad=fdm["aero/alpha-rad"],
            pitch_rad=fdm["attitude/theta-rad"],
        )

    def _set_wind(self, speed_m_s: float, towards_rad: float) -> None:
        # JSBSim quirk: the magnitude first, or the direction is lost on a zero vector.
        self.fdm["atmosphere/wind-mag-fps"] = speed_m_s / FT
        self.fdm["atmosphere/psiw-rad"] = towards_rad % (2 * math.pi)

    def _set_turbulence(self, turbulence: str, model: str) -> None:
        if turbulence == "none":
            return
        speed_20ft, severity = TURBULENCE_LEVELS[turbulence]
        self.fdm["atmosphere/turb-type"] = TURBULENCE_TYPES[model]
        self.fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = speed_20ft
        self.fdm["atmosphere/turbulence/milspec/severity"] = severity

    def set_ground_m(self, ground_m: float) -> None:
        """Put JSBSim's ground under the aircraft at `ground_m` AMSL (the scenario's
        terrain there), so its gear meets the scenario's ground, not sea level."""
        self._terrain_ft(ground_m / FT)

    def steer(self, command: float) -> None:
        """Nose-wheel steering, -1..1 (positive turns right)."""
        self._steer(command)

    def state(self) -> AircraftState:
        """The aircraft's state now (STATE_PROPERTIES), JSBSim units."""
        return AircraftState._make([get() for get in self._getters])

    def command(self, aileron: float, elevator: float, rudder: float, throttle: float) -> None:
        s = self._setters
        s[0](aileron)
        s[1](elevator)
        s[2](rudder)
        s[3](throttle)

    def height_above_ground_m(self) -> float:
        """Height above JSBSim's own ground (sea level here, not the scenario's terrain)."""
        return float(self._h_agl_ft()) * FT

    def run(self, steps: int) -> None:
        run = self._run
        for _ in range(steps):
            run()

    @property
    def sim_time_s(self) -> float:
        return float(self.fdm.get_sim_time())

    @property
    def throttle_position(self) -> float:
        return float(self._throttle_pos())
