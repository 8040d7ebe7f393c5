"""The autopilot below guidance: TECS for height and speed, attitude loops, yaw damper.

TECS (Lambregts' total-energy control, as in ArduPilot's AP_TECS) works in energy height
(metres): throttle drives the total energy rate E' = h' + V V'/g to its demand, pitch the
balance B' = h' - V V'/g. Climb and sink demands are clipped to the scenario's climb and
dive angles. The inner loops drive JSBSim's normalised commands (fcs/*-cmd-norm); their
signs follow JSBSim: +elevator pitches nose down, +aileron rolls right, +rudder yaws left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

G = 9.80665


def _clip(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


@dataclass(frozen=True, kw_only=True)
class TecsGains:
    height_rate_per_s: float = 0.25  # climb-rate demand per metre of height error
    speed_rate_per_s: float = 0.2  # acceleration demand per m/s of speed error
    max_accel_m_s2: float = 1.0
    throttle_per_energy_rate: float = 0.06  # feed-forward, throttle per m/s of E'
    throttle_p: float = 0.10  # throttle per m/s of E' error
    throttle_i: float = 0.06  # per second
    pitch_damping: float = 0.5  # extra B' error fed to the flight-path demand
    pitch_i: float = 0.15  # per second, on B' error (m/s)
    max_pitch_rad: float = math.radians(15.0)
    speed_filter_s: float = 2.0  # complementary filter: trust in the airspeed reading


@dataclass(frozen=True, kw_only=True)
class AttitudeGains:
    roll_p: float = 1.6  # aileron per radian of bank error
    roll_i: float = 0.3  # per second
    roll_rate_d: float = 0.35  # aileron per rad/s of roll rate
    pitch_p: float = 4.0  # elevator per radian of pitch error
    pitch_i: float = 2.0  # per second
    pitch_rate_d: float = 1.0  # elevator per rad/s of pitch rate (beyond the turn's)
    yaw_rate_d: float = 1.0  # rudder per rad/s of yaw rate beyond the coordinated one


class Tecs:
    def __init__(
        self,
        *,
        gains: TecsGains,
        throttle_trim: float,
        alpha_trim_rad: float,
        max_climb_rad: float,
        max_dive_rad: float,
        speed_m_s: float,
    ) -> None:
        self.gains = gains
        self.throttle_trim = throttle_trim
        self.alpha_trim_rad = alpha_trim_rad
        self.sin_climb = math.sin(max_climb_rad)
        self.sin_dive = math.sin(max_dive_rad)
        self._throttle_i = 0.0
        self._balance_i = 0.0
        self._speed = speed_m_s  # filtered airspeed
        self._accel = 0.0
        self.throttle = throttle_trim
        self.pitch_rad = alpha_trim_rad

    def update(
        self,
        *,
        dt: float,
        height_m: float,
        climb_m_s: float,
        speed_m_s: float,
        accel_along_m_s2: float,
        height_demand_m: float,
        climb_feedforward_m_s: float,
        speed_demand_m_s: float,
        bank_rad: float,
    ) -> tuple[float, float]:
        """(throttle 0..1, pitch demand rad) for this control period."""
        g = self.gains
        # Gusts jolt the airspeed reading; the inertial acceleration along the flight path
        # does not. A complementary filter blends the two (ArduPilot's TECS does the same
        # with the IMU), so the energy loops chase the aircraft's energy, not the gusts.
        self._accel = accel_along_m_s2
        self._speed += dt * (accel_along_m_s2 + (speed_m_s - self._speed) / g.speed_filter_s)
        speed_m_s = self._speed
        v = max(speed_m_s, 5.0)
        climb_dem = climb_feedforward_m_s + g.height_rate_per_s * (height_demand_m - height_m)
        climb_dem = _clip(climb_dem, -v * self.sin_dive, v * self.sin_climb)
        accel_dem = _clip(
            g.speed_rate_per_s * (speed_demand_m_s - speed_m_s), -g.max_accel_m_s2, g.max_accel_m_s2
        )
        kinetic_dem = v * accel_dem / G
        kinetic = v * self._accel / G
        energy_err = (climb_dem + kinetic_dem) - (climb_m_s + kinetic)
        throttle = (
            self.throttle_trim
            + g.throttle_per_energy_rate * (climb_dem + kinetic_dem)
            + g.throttle_p * energy_err
            + self._throttle_i
        )
        # Integrate only while the throttle is not pinned against the way it is pushed.
        if not ((throttle >= 1.0 and energy_err > 0) or (throttle <= 0.0 and energy_err < 0)):
            self._throttle_i = _clip(self._throttle_i + g.throttle_i * energy_err * dt, -0.6, 0.6)
        self.throttle = _clip(throttle, 0.0, 1.0)

        balance_err = (climb_dem - kinetic_dem) - (climb_m_s - kinetic)
        gamma = (climb_dem - kinetic_dem + g.pitch_damping * balance_err + self._balance_i) / v
        # A banked wing needs more angle of attack for the same lift (n = 1 / cos(bank)).
        pitch = gamma + self.alpha_trim_rad / max(math.cos(bank_rad), 0.5)
        if abs(pitch) < g.max_pitch_rad or pitch * balance_err < 0:
            self._balance_i = _clip(self._balance_i + g.pitch_i * balance_err * dt, -5.0, 5.0)
        self.pitch_rad = _clip(pitch, -g.max_pitch_rad, g.max_pitch_rad)
        return self.throttle, self.pitch_rad


class AttitudeController:
    """Bank and pitch hold on aileron and elevator, with a yaw damper on the rudder."""

    def __init__(
        self, *, gains: AttitudeGains, aileron_trim: float, elevator_trim: float, rudder_trim: float
    ) -> None:
        self.gains = gains
        self._roll_i = aileron_trim
        self._pitch_i = elevator_trim
        self.rudder_trim = rudder_trim

    def update(
        self,
        *,
        dt: float,
        bank_demand_rad: float,
        pitch_demand_rad: float,
        roll_rad: float,
        pitch_rad: float,
        p: float,
        q: float,
        r: float,
        speed_m_s: float,
    ) -> tuple[float, float, float]:
        """(aileron, elevator, rudder), each -1..1."""
        g = self.gains
        v = max(speed_m_s, 5.0)
        roll_err = bank_demand_rad - roll_rad
        aileron = g.roll_p * roll_err - g.roll_rate_d * p + self._roll_i
        if abs(aileron) < 1.0:
            self._roll_i = _clip(self._roll_i + g.roll_i * roll_err * dt, -0.3, 0.3)
        # In a coordinated turn the body pitches at g/V sin(phi) tan(phi) and yaws at
        # g/V tan(phi) cos(theta): damp only what is beyond those.
        tan_phi = math.tan(roll_rad)
        q_turn = G / v * math.sin(roll_rad) * tan_phi
        r_turn = G / v * tan_phi * math.cos(pitch_rad)
        pitch_err = pitch_demand_rad - pitch_rad
        elevator = -(g.pitch_p * pitch_err) + g.pitch_rate_d * (q - q_turn) + self._pitch_i
        if abs(elevator) < 1.0:
            self._pitch_i = _clip(self._pitch_i - g.pitch_i * pitch_err * dt, -0.8, 0.8)
        rudder = self.rudder_trim + g.yaw_rate_d * (r - r_turn)
        return _clip(aileron, -1.0, 1.0), _clip(elevator, -1.0, 1.0), _clip(rudder, -1.0, 1.0)
