"""Circling a point with the validation flight's aircraft and controllers (LOITER, RTL,
and the loiter a mission ends on), for the SITL vehicle once it leaves the mission path.

Lateral: the orbit vector field of Nelson, Barber, McLain and Beard (2007): the course
demand is the bearing from the centre plus 90 degrees plus atan(k (d - R) / R), which
points at the centre from far away and along the circle on it; bank = the circle's
coordinated bank near it plus a proportional term on the course error. Longitudinal:
the flight's TECS holding the loiter altitude at the loiter speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightsim.aircraft import FT
from flightsim.fly import Flight, LocalProjection
from flightsim.guidance import G

ORBIT_GAIN = 2.0  # k of the vector field: how sharply the course turns onto the circle
COURSE_GAIN = 1.0  # rad of bank per rad of course error (about a 5 s course time constant)


@dataclass(frozen=True, kw_only=True)
class Orbit:
    """A circle to hold: centre in local metres, altitude AMSL, clockwise seen from above
    when `clockwise` (ArduPilot: positive loiter radius)."""

    x_m: float
    y_m: float
    radius_m: float
    altitude_m: float
    speed_m_s: float
    clockwise: bool = True


class OrbitFlight:
    """Flies `flight`'s aircraft around an orbit, one control period per `step()`."""

    def __init__(self, flight: Flight, projection: LocalProjection, orbit: Orbit) -> None:
        self.flight = flight
        self.orbit = orbit
        self._project = projection
        s = flight.aircraft.state()
        self._velocity = (s.v_north_fps * FT, s.v_east_fps * FT, s.v_down_fps * FT)

    def step(self) -> None:
        flight, orbit = self.flight, self.orbit
        s = flight.aircraft.state()
        x, y = self._project(s.latitude_deg, s.longitude_deg)
        v_n, v_e, v_d = s.v_north_fps * FT, s.v_east_fps * FT, s.v_down_fps * FT
        speed = s.airspeed_fps * FT
        direction = 1.0 if orbit.clockwise else -1.0
        dx, dy = x - orbit.x_m, y - orbit.y_m
        distance = math.hypot(dx, dy)
        bearing = math.atan2(dx, dy)  # from the centre, clockwise from north
        off = (distance - orbit.radius_m) / orbit.radius_m
        course_dem = bearing + direction * (0.5 * math.pi + math.atan(ORBIT_GAIN * off))
        course = math.atan2(v_e, v_n)
        error = (course_dem - course + math.pi) % (2.0 * math.pi) - math.pi
        ground = max(math.hypot(v_n, v_e), 1.0)
        near = max(0.0, 1.0 - abs(off))
        feed_forward = direction * math.atan(ground * ground / (G * orbit.radius_m)) * near
        limit = math.radians(flight.spec.max_bank_deg)
        bank = max(-limit, min(limit, feed_forward + COURSE_GAIN * error))
        dt = flight.dt_s
        a_n, a_e, a_d = ((a - b) / dt for a, b in zip((v_n, v_e, v_d), self._velocity, strict=True))
        self._velocity = (v_n, v_e, v_d)
        accel_along = math.cos(s.pitch_rad) * (
            a_n * math.cos(s.yaw_rad) + a_e * math.sin(s.yaw_rad)
        ) - a_d * math.sin(s.pitch_rad)
        throttle, pitch_dem = flight.tecs.update(
            dt=dt,
            height_m=s.altitude_ft * FT,
            climb_m_s=-v_d,
            speed_m_s=speed,
            accel_along_m_s2=accel_along,
            height_demand_m=orbit.altitude_m,
            climb_feedforward_m_s=0.0,
            speed_demand_m_s=orbit.speed_m_s,
            bank_rad=s.roll_rad,
        )
        flight.actuate(bank, pitch_dem, throttle, s, speed)
