"""The SITL vehicle: a JSBSim aircraft behind an ArduPlane-like MAVLink autopilot."""

from flightsim.sitl.missions import VehicleMissions, check_item
from flightsim.sitl.params import VehicleParams
from flightsim.sitl.vehicle import PlaneMode, SitlOptions, SitlVehicle, run_sitl, stop_on_signals

__all__ = [
    "PlaneMode",
    "SitlOptions",
    "SitlVehicle",
    "VehicleMissions",
    "VehicleParams",
    "check_item",
    "run_sitl",
    "stop_on_signals",
]
