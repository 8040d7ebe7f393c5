"""Local frame <-> WGS-84 conversion.

Convention: x east and y north in metres are the geodesic (Vincenty, WGS-84) offset of a
point from the frame's home, i.e. an azimuthal-equidistant projection about home; z is the
altitude above mean sea level in metres. Unlike a tangent-plane ENU frame, z stays an
altitude everywhere (a tangent plane drops ~8 m below the ellipsoid 10 km out), which is
what autopilots, terrain and the flight model all speak. Round trips are exact to well
under 1e-7 degrees.

Every reader checks its coordinates (latitude -90 to 90, longitude -180 to 180, finite)
and their distance from home (`great_circle_m`) before it projects them; the checks here
are the last guard, a ValueError (a bug of ours if a file's value gets this far).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pymap3d import vincenty


@dataclass(frozen=True, kw_only=True)
class GeoFrame:
    """The anchor of the local frame: home position (altitude above mean sea level)."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0

    def __post_init__(self) -> None:
        problem = latlon_problem(self.latitude_deg, self.longitude_deg)
        if problem is not None or not math.isfinite(self.altitude_m):
            raise ValueError(f"home: {problem or f'altitude {self.altitude_m!r} is not finite'}")

    def great_circle_m(
        self, latitude_deg: ArrayLike, longitude_deg: ArrayLike
    ) -> NDArray[np.float64]:
        """The distance from home on a sphere of the Earth's mean radius (within 0.6 % of
        the geodesic), for range checks before projecting: Vincenty's iteration, which
        `to_local` runs, loses its way near the antipode."""
        lat1, lon1 = math.radians(self.latitude_deg), math.radians(self.longitude_deg)
        lat2 = np.radians(np.asarray(latitude_deg, dtype=float))
        dlon = np.radians(np.asarray(longitude_deg, dtype=float)) - lon1
        # The haversine form, clipped: exact at short range, defined at the antipode.
        h = np.sin((lat2 - lat1) / 2) ** 2 + math.cos(lat1) * np.cos(lat2) * np.sin(dlon / 2) ** 2
        return np.asarray(2 * MEAN_RADIUS_M * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0))))

    def to_geodetic(self, enu_m: ArrayLike) -> NDArray[np.float64]:
        """(..., 3) local [x, y, z] metres -> (..., 3) [lat_deg, lon_deg, alt_amsl_m]."""
        p = np.asarray(enu_m, dtype=float)
        x, y = p[..., 0], p[..., 1]
        dist = np.hypot(x, y)
        azimuth = np.degrees(np.arctan2(x, y)) % 360.0
        lat, lon = vincenty.vreckon(
            self.latitude_deg, self.longitude_deg, np.ravel(dist), np.ravel(azimuth)
        )
        lat = np.reshape(np.asarray(lat, dtype=float), x.shape)
        lon = np.reshape(np.asarray(lon, dtype=float), x.shape)
        # vreckon is not defined for a zero range in every version: home maps to home.
        at_home = dist == 0.0
        lat = np.where(at_home, self.latitude_deg, lat)
        lon = np.where(at_home, self.longitude_deg, lon)
        lon = (lon + 180.0) % 360.0 - 180.0
        return np.stack([lat, lon, p[..., 2]], axis=-1)

    def to_local(self, geo: ArrayLike) -> NDArray[np.float64]:
        """(..., 3) [lat_deg, lon_deg, alt_amsl_m] -> (..., 3) local [x, y, z] metres."""
        g = np.asarray(geo, dtype=float)
        lat, lon = g[..., 0], g[..., 1]
        if not (np.all(np.abs(lat) <= 90.0) and np.all(np.abs(lon) <= 180.0)):
            raise ValueError("latitudes must be finite, -90 to 90, longitudes -180 to 180")
        flat_lat, flat_lon = np.ravel(lat), np.ravel(lon)
        same = (flat_lat == self.latitude_deg) & (flat_lon == self.longitude_deg)
        dist = np.zeros(flat_lat.shape)
        azimuth = np.zeros(flat_lat.shape)
        if np.any(~same):
            d, a = vincenty.vdist(
                self.latitude_deg, self.longitude_deg, flat_lat[~same], flat_lon[~same]
            )
            dist[~same] = np.asarray(d, dtype=float)
            azimuth[~same] = np.asarray(a, dtype=float)
        az = np.radians(azimuth)
        x = np.reshape(dist * np.sin(az), lat.shape)
        y = np.reshape(dist * np.cos(az), lat.shape)
        return np.stack([x, y, g[..., 2]], axis=-1)


MEAN_RADIUS_M = 6_371_008.8  # IUGG mean Earth radius


def latlon_problem(latitude_deg: object, longitude_deg: object) -> str | None:
    """What is wrong with a latitude and longitude (a number that is not one, out of range,
    not finite), or None."""
    for name, value, bound in (("latitude", latitude_deg, 90), ("longitude", longitude_deg, 180)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            found = str(value).lower() if isinstance(value, bool) else f"{value!r:.40}"
            return f"{name}: expected a number, found {found}"
        if not -bound <= value <= bound:  # NaN fails this too
            return f"{name} {show_number(value)} is outside -{bound} to {bound} degrees"
    return None


def show_number(value: float | np.integer[Any] | np.floating[Any]) -> str:
    """A number for a message: an integer of thousands of digits is not printed whole (nor
    turned into a float, which it would overflow)."""
    if isinstance(value, int | np.integer) and abs(int(value)) >= 10**15:
        digits = int(int(value).bit_length() * math.log10(2)) + 1  # str() refuses 4301 digits
        return f"(an integer of about {digits} digits)"
    return f"{float(value):.10g}"
