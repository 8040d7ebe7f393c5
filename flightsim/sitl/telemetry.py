"""What only the vehicle sends and the ground station never decodes: its telemetry (position,
attitude, HUD, system status, home, mission progress), command acks, version and status
texts, in the project's own terms.

Each message packs itself with the pymavlink encoder the link hands it (`encode`, the
`mavlink.Report` protocol), so the link's one adapter (mission_planner/link/mavlink.py)
carries them without knowing them, and the ground station's side holds none of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mission_planner.link.mavlink import ParamValue

Target = tuple[int, int]  # (system, component) the message is addressed to


def _clip16(value: float) -> int:
    return max(-32768, min(32767, round(value)))


@dataclass(frozen=True, kw_only=True)
class CommandAck:
    command: int
    result: int  # MAV_RESULT

    def encode(self, mav: Any, target: Target) -> Any:
        ts, tc = target
        return mav.command_ack_encode(
            self.command, self.result, target_system=ts, target_component=tc
        )


@dataclass(frozen=True, kw_only=True)
class GlobalPosition:
    time_boot_ms: int
    latitude_deg: float
    longitude_deg: float
    altitude_m: float  # above mean sea level
    relative_altitude_m: float  # above home
    velocity_north_m_s: float
    velocity_east_m_s: float
    velocity_down_m_s: float
    heading_deg: float

    def encode(self, mav: Any, target: Target) -> Any:
        return mav.global_position_int_encode(
            self.time_boot_ms,
            round(self.latitude_deg * 1e7),
            round(self.longitude_deg * 1e7),
            round(self.altitude_m * 1000),
            round(self.relative_altitude_m * 1000),
            _clip16(self.velocity_north_m_s * 100),
            _clip16(self.velocity_east_m_s * 100),
            _clip16(self.velocity_down_m_s * 100),
            round(self.heading_deg % 360.0 * 100) % 36000,
        )


@dataclass(frozen=True, kw_only=True)
class Attitude:
    time_boot_ms: int
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float

    def encode(self, mav: Any, target: Target) -> Any:
        return mav.attitude_encode(
            self.time_boot_ms,
            self.roll_rad,
            self.pitch_rad,
            self.yaw_rad,
            self.roll_rate_rad_s,
            self.pitch_rate_rad_s,
            self.yaw_rate_rad_s,
        )


@dataclass(frozen=True, kw_only=True)
class VfrHud:
    airspeed_m_s: float
    groundspeed_m_s: float
    heading_deg: float
    throttle_percent: float
    altitude_m: float
    climb_m_s: float

    def encode(self, mav: Any, target: Target) -> Any:
        return mav.vfr_hud_encode(
            self.airspeed_m_s,
            self.groundspeed_m_s,
            round(self.heading_deg) % 360,
            max(0, min(100, round(self.throttle_percent))),
            self.altitude_m,
            self.climb_m_s,
        )


@dataclass(frozen=True, kw_only=True)
class SysStatus:
    sensors: int  # MAV_SYS_STATUS_SENSOR bits, present, enabled and healthy alike
    load_percent: float
    battery_voltage_v: float
    battery_remaining_percent: int
    drop_rate_percent: float = 0.0

    def encode(self, mav: Any, target: Target) -> Any:
        bits = self.sensors
        return mav.sys_status_encode(
            bits, bits, bits,
            max(0, min(1000, round(self.load_percent * 10))),
            round(self.battery_voltage_v * 1000),
            -1,
            self.battery_remaining_percent,
            max(0, min(10000, round(self.drop_rate_percent * 100))),
            0, 0, 0, 0, 0,
        )  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class HomePositionReport:
    latitude_deg: float
    longitude_deg: float
    altitude_m: float

    def encode(self, mav: Any, target: Target) -> Any:
        return mav.home_position_encode(
            round(self.latitude_deg * 1e7),
            round(self.longitude_deg * 1e7),
            round(self.altitude_m * 1000),
            0.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
        )  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class MissionCurrent:
    seq: int
    total: int  # items in the mission
    mission_state: int  # MISSION_STATE

    def encode(self, mav: Any, target: Target) -> Any:
        return mav.mission_current_encode(
            self.seq, total=self.total, mission_state=self.mission_state
        )


@dataclass(frozen=True, kw_only=True)
class MissionItemReached:
    seq: int

    def encode(self, mav: Any, target: Target) -> Any:
        return mav.mission_item_reached_encode(self.seq)


@dataclass(frozen=True, kw_only=True)
class AutopilotVersion:
    capabilities: int  # MAV_PROTOCOL_CAPABILITY bits
    flight_sw_version: int = 0

    def encode(self, mav: Any, target: Target) -> Any:
        return mav.autopilot_version_encode(
            self.capabilities, self.flight_sw_version, 0, 0, 0,
            [0] * 8, [0] * 8, [0] * 8, 0, 0, 0,
        )  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class StatusText:
    severity: int  # MAV_SEVERITY
    text: str

    def encode(self, mav: Any, target: Target) -> Any:
        return mav.statustext_encode(self.severity, self.text.encode("utf-8")[:50])


# Everything the vehicle sends besides the mission protocol's messages (a PARAM_VALUE is
# the parameter protocol's, which the ground station decodes: it stays with the link).
VehicleReport = (
    CommandAck
    | GlobalPosition
    | Attitude
    | VfrHud
    | SysStatus
    | HomePositionReport
    | MissionCurrent
    | MissionItemReached
    | AutopilotVersion
    | StatusText
    | ParamValue
)
