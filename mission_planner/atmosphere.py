"""The International Standard Atmosphere's troposphere: density with altitude, and the true
and equivalent airspeeds it relates (autopilots command EAS, the aircraft flies TAS). The
one copy the mission's speeds and parameters, the path's loiter radii and the flight use."""

from __future__ import annotations

import math

# ISA troposphere: density ratio sigma = (1 - L h / T0)^(g M / (R L) - 1).
_ISA_LAPSE_PER_M = 2.25577e-5
_ISA_DENSITY_EXPONENT = 4.25588
_EARTH_RADIUS_M = 6_356_766.0  # the ISA's, for geopotential altitude


def density_ratio(altitude_amsl_m: float) -> float:
    """ISA density over sea-level density at a geometric altitude, in the troposphere
    (clamped to -500 m .. 11 km); the standard is written in geopotential altitude."""
    z = min(max(altitude_amsl_m, -500.0), 11_000.0)
    h = _EARTH_RADIUS_M * z / (_EARTH_RADIUS_M + z)
    return float((1.0 - _ISA_LAPSE_PER_M * h) ** _ISA_DENSITY_EXPONENT)


def eas_from_tas(tas_m_s: float, altitude_amsl_m: float) -> float:
    """Equivalent airspeed for a true airspeed at an altitude (ISA): TAS sqrt(sigma)."""
    return tas_m_s * math.sqrt(density_ratio(altitude_amsl_m))


def tas_from_eas(eas_m_s: float, altitude_amsl_m: float) -> float:
    return eas_m_s / math.sqrt(density_ratio(altitude_amsl_m))
