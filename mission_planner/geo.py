"""Local frame <-> WGS-84 conversion.

Convention: x east and y north in metres are the geodesic (Vincenty, WGS-84) offset of a
point from the frame's home, i.e. an azimuthal-equidistant projection about home; z is the
altitude above mean sea level in metres. Unlike a tangent-plane ENU frame, z stays an
altitude everywhere (a tangent plane drops ~8 m below the ellipsoid 10 km out), which is
what autopilots, terrain and the flight model all speak. Round trips are exact to well
under 1e-7 degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pymap3d import vincenty


@dataclass(frozen=True, kw_only=True)
class GeoFrame:
    """The anchor of the local frame: home position (altitude above mean sea level)."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0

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
