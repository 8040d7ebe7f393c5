"""Lateral guidance: L1 nonlinear guidance (Park, Deyst and How 2004) along the fillet path.

The reference point sits on the path a chord L1 ahead of the aircraft; the lateral
acceleration a = K V^2 / L1 sin(eta) steers the ground velocity onto it, and the bank is
atan(a / g). With K = 2 (damping 1/sqrt 2) the law holds a circle of radius R exactly
(eta = asin(L1 / 2R) gives a = V^2 / R), so the fillets need no feed-forward. As in
ArduPilot's AP_L1_Control, L1 = zeta * T * V / pi grows with ground speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightsim.path import FilletPath, PathTracker

G = 9.80665


@dataclass(frozen=True, kw_only=True)
class L1Gains:
    period_s: float = 12.0  # T: the L1 period of ArduPilot's NAVL1_PERIOD
    damping: float = 1.0 / math.sqrt(2.0)  # zeta; K = 4 zeta^2 = 2 tracks arcs exactly
    min_l1_m: float = 40.0


@dataclass(frozen=True, kw_only=True, slots=True)
class LateralCommand:
    bank_rad: float
    l1_m: float
    eta_rad: float


class L1Guidance:
    def __init__(self, path: FilletPath, *, gains: L1Gains, max_bank_rad: float) -> None:
        self.path = path
        self.tracker = PathTracker(path)
        self.gains = gains
        self.max_bank_rad = max_bank_rad
        self._k = 4.0 * gains.damping**2
        self._l1_scale = gains.damping * gains.period_s / math.pi

    def update(self, x: float, y: float, v_east: float, v_north: float) -> LateralCommand:
        tracker = self.tracker
        tracker.update(x, y)
        speed = max(math.hypot(v_east, v_north), 1.0)
        l1 = max(self._l1_scale * speed, self.gains.min_l1_m)
        xte = tracker.cross_track_m
        # Along-path offset putting the reference point about L1 from the aircraft; far
        # off the path it shrinks, so the aircraft turns to meet the path at a steep angle.
        ahead = math.sqrt(max(l1 * l1 - xte * xte, 0.0625 * l1 * l1))
        tx, ty, _ = self.path.point_at(tracker.station_m + ahead, tracker.piece)
        los_x, los_y = tx - x, ty - y
        eta = math.atan2(v_east * los_y - v_north * los_x, v_east * los_x + v_north * los_y)
        eta = max(-0.5 * math.pi, min(0.5 * math.pi, eta))
        # Park's law with the true distance to the reference point: exact on arcs.
        distance = max(math.hypot(los_x, los_y), 0.25 * l1)
        accel = self._k * speed * speed / distance * math.sin(eta)
        # eta > 0: the point is to the left (counter-clockwise), bank left (negative roll).
        bank = -math.atan(accel / G)
        bank = max(-self.max_bank_rad, min(self.max_bank_rad, bank))
        return LateralCommand(bank_rad=bank, l1_m=l1, eta_rad=eta)
