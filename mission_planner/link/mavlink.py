"""The project's one pymavlink adapter: connections, heartbeats, signing, telemetry logs
and mission messages.

Everything else speaks `MissionItem` and the small message types below through `Link`;
pymavlink's process-global dialect, string-parsed connection factory and loose
`recv_match` timeouts stay in this module. MAVLink numbers come from pymavlink's
generated ardupilotmega dialect (which includes common.xml), never typed by hand.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import os
import re
import select
import socket
import struct
import time
from dataclasses import dataclass, replace
from enum import IntEnum
from pathlib import Path
from typing import Any, Protocol

# pymavlink picks its wire protocol from this variable when a dialect is loaded, and
# loads one at import: set it first, then load the dialect again below in case another
# module imported mavutil before us without it.
os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mission_planner.fileio import open_output_stream
from mission_planner.link.clock import MONOTONIC, Clock
from mission_planner.link.errors import BadConnection, NoHeartbeat
from mission_planner.mission.model import (
    MavAutopilot,
    MavFrame,
    MavType,
    MissionItem,
    autopilot_name,
    mav_type_name,
)

log = logging.getLogger(__name__)

DIALECT = "ardupilotmega"  # only if none is loaded; every standard one includes common.xml
GCS_SYSTEM_ID = 255  # the ground stations' system id (ArduPilot's MAV_GCS_SYSID default)
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # QGC's and Mission Planner's
# The component ids a private MAVLink network may use for anything (USER1..USER75). Each
# process takes one of them by default, so that two uavplan processes talking to one
# vehicle are two ground stations to it: a vehicle tells uploads apart by the sender's
# (system, component) alone (ArduPilot's MissionItemProtocol, PX4's mavlink_mission).
SOURCE_COMPONENTS = range(mavlink.MAV_COMP_ID_USER1, mavlink.MAV_COMP_ID_USER75 + 1)


def process_component_id(pid: int | None = None) -> int:
    """This process's own component id among `SOURCE_COMPONENTS`, from its process id:
    processes started together have nearby pids, hence different ids."""
    pid = os.getpid() if pid is None else pid
    return SOURCE_COMPONENTS[pid % len(SOURCE_COMPONENTS)]


HEARTBEAT_PERIOD_S = 1.0
DEFAULT_GCS_URL = "udpin:0.0.0.0:14550"  # where QGroundControl and MAVProxy listen
_INT32 = (-(2**31), 2**31 - 1)
FLOAT32_MAX = 3.4028234663852886e38


class MissionType(IntEnum):
    """MAV_MISSION_TYPE: the three lists a vehicle keeps (and ALL, for clearing)."""

    MISSION = mavlink.MAV_MISSION_TYPE_MISSION
    FENCE = mavlink.MAV_MISSION_TYPE_FENCE
    RALLY = mavlink.MAV_MISSION_TYPE_RALLY
    ALL = mavlink.MAV_MISSION_TYPE_ALL


class MissionResult(IntEnum):
    """MAV_MISSION_RESULT: what a MISSION_ACK says."""

    ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
    ERROR = mavlink.MAV_MISSION_ERROR
    UNSUPPORTED_FRAME = mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    UNSUPPORTED = mavlink.MAV_MISSION_UNSUPPORTED
    NO_SPACE = mavlink.MAV_MISSION_NO_SPACE
    INVALID = mavlink.MAV_MISSION_INVALID
    INVALID_PARAM1 = mavlink.MAV_MISSION_INVALID_PARAM1
    INVALID_PARAM2 = mavlink.MAV_MISSION_INVALID_PARAM2
    INVALID_PARAM3 = mavlink.MAV_MISSION_INVALID_PARAM3
    INVALID_PARAM4 = mavlink.MAV_MISSION_INVALID_PARAM4
    INVALID_PARAM5_X = mavlink.MAV_MISSION_INVALID_PARAM5_X
    INVALID_PARAM6_Y = mavlink.MAV_MISSION_INVALID_PARAM6_Y
    INVALID_PARAM7 = mavlink.MAV_MISSION_INVALID_PARAM7
    INVALID_SEQUENCE = mavlink.MAV_MISSION_INVALID_SEQUENCE
    DENIED = mavlink.MAV_MISSION_DENIED
    OPERATION_CANCELLED = mavlink.MAV_MISSION_OPERATION_CANCELLED


class CommandResult(IntEnum):
    """MAV_RESULT: what a COMMAND_ACK says."""

    ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
    TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    DENIED = mavlink.MAV_RESULT_DENIED
    UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
    FAILED = mavlink.MAV_RESULT_FAILED
    IN_PROGRESS = mavlink.MAV_RESULT_IN_PROGRESS


# ---------------------------------------------------------------------------------------
# The mission messages, in the project's own terms. A Link carries only these.


@dataclass(frozen=True, kw_only=True)
class MissionCount:
    count: int
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True, kw_only=True)
class MissionRequest:
    """MISSION_REQUEST_INT, or the deprecated float MISSION_REQUEST when `legacy`."""

    seq: int
    mission_type: int = MissionType.MISSION
    legacy: bool = False


@dataclass(frozen=True, kw_only=True)
class MissionItemMessage:
    """MISSION_ITEM_INT: one item and the list it belongs to."""

    item: MissionItem
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True, kw_only=True)
class MissionAck:
    result: int  # MAV_MISSION_RESULT
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True, kw_only=True)
class MissionRequestList:
    mission_type: int = MissionType.MISSION


@dataclass(frozen=True, kw_only=True)
class MissionClearAll:
    mission_type: int = MissionType.MISSION


MissionMessage = (
    MissionCount
    | MissionRequest
    | MissionItemMessage
    | MissionAck
    | MissionRequestList
    | MissionClearAll
)


# ---------------------------------------------------------------------------------------
# What a vehicle receives besides the mission protocol, and what it sends back. Units in
# names; the adapter does the MAVLink scaling (degrees * 1e7, millimetres, centidegrees).


@dataclass(frozen=True, kw_only=True)
class Command:
    """COMMAND_LONG, or COMMAND_INT (`frame` set; params 5 and 6 then in degrees)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    confirmation: int = 0
    frame: int | None = None


@dataclass(frozen=True, kw_only=True)
class SetMode:
    """The SET_MODE message (what MAVProxy's `mode` sends)."""

    base_mode: int
    custom_mode: int


@dataclass(frozen=True, kw_only=True)
class MissionSetCurrent:
    """The MISSION_SET_CURRENT message (MAVProxy's `wp set`)."""

    seq: int


# ---------------------------------------------------------------------------------------
# The parameter protocol. Values are MAV_PARAM_TYPE-typed but travel in a float32 field:
# ArduPilot puts an integer's value there (C cast, exact up to 2**24), the MAVLink default
# (PX4, MAVSDK) its bytes (bytewise). The adapter converts; these carry plain numbers.


class ParamType(IntEnum):
    """MAV_PARAM_TYPE: what a parameter's value is on the vehicle."""

    UINT8 = mavlink.MAV_PARAM_TYPE_UINT8
    INT8 = mavlink.MAV_PARAM_TYPE_INT8
    UINT16 = mavlink.MAV_PARAM_TYPE_UINT16
    INT16 = mavlink.MAV_PARAM_TYPE_INT16
    UINT32 = mavlink.MAV_PARAM_TYPE_UINT32
    INT32 = mavlink.MAV_PARAM_TYPE_INT32
    REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


PARAM_ID_LEN = 16  # PARAM_*.param_id is char[16], without a NUL when all 16 are used
# struct format and range of each integer type, as its bytes sit in the float field.
_PARAM_INTS: dict[int, tuple[str, int, int]] = {
    ParamType.UINT8: ("<B", 0, 2**8 - 1),
    ParamType.INT8: ("<b", -(2**7), 2**7 - 1),
    ParamType.UINT16: ("<H", 0, 2**16 - 1),
    ParamType.INT16: ("<h", -(2**15), 2**15 - 1),
    ParamType.UINT32: ("<I", 0, 2**32 - 1),
    ParamType.INT32: ("<i", -(2**31), 2**31 - 1),
}


def param_type_name(param_type: int) -> str:
    """MAV_PARAM_TYPE by name, e.g. 9 -> 'REAL32'."""
    entry = mavlink.enums["MAV_PARAM_TYPE"].get(param_type)
    name = entry.name if entry is not None and entry.name else f"MAV_PARAM_TYPE({param_type})"
    return name.removeprefix("MAV_PARAM_TYPE_")


def is_integer_param(param_type: int) -> bool:
    return param_type in _PARAM_INTS


def param_to_wire(value: float, param_type: int, *, c_cast: bool) -> bytes:
    """The four bytes of PARAM_VALUE/PARAM_SET's float field that carry `value` as a
    `param_type` (C cast: the value as a float32, ArduPilot's; else the integer's own bytes,
    zero-padded). ValueError for a value the type cannot hold."""
    ints = _PARAM_INTS.get(param_type)
    if ints is None:  # REAL32, and the 64-bit types PARAM_VALUE cannot carry anyway
        if math.isfinite(value) and abs(value) > 3.4028234663852886e38:
            raise ValueError(f"expected a float32 (at most 3.4e38 either way), found {value!r}")
        return struct.pack("<f", value)
    fmt, low, high = ints
    if not (math.isfinite(value) and float(value).is_integer() and low <= value <= high):
        shown = int(value) if math.isfinite(value) and float(value).is_integer() else value
        raise ValueError(f"expected a whole number in {low}..{high}, found {shown!r}")
    if c_cast:
        return struct.pack("<f", value)
    return struct.pack(fmt, int(value)).ljust(4, b"\0")


def param_from_wire(raw: bytes, param_type: int, *, c_cast: bool) -> float:
    """The value that the float field's four bytes `raw` carry for a `param_type`."""
    raw = raw[:4].ljust(4, b"\0")
    ints = _PARAM_INTS.get(param_type)
    if ints is None or c_cast:
        return float(struct.unpack("<f", raw)[0])
    fmt = ints[0]
    return float(struct.unpack_from(fmt, raw)[0])


def _param_id(name: str) -> bytes:
    data = name.encode("ascii", errors="replace")
    if not data or len(data) > PARAM_ID_LEN:
        raise ValueError(f"expected a parameter name of 1 to {PARAM_ID_LEN} characters: {name!r}")
    return data


def _wire_float(msg: Any) -> bytes:
    """The first four payload bytes of a received message (PARAM_VALUE's and PARAM_SET's
    float), from its buffer: a bytewise integer may be a signalling NaN, which pymavlink's
    Python float has already quietened."""
    buf = bytes(msg.get_msgbuf())
    start = 10 if buf[:1] == b"\xfd" else 6  # MAVLink 2 header, else MAVLink 1
    return buf[start : start + min(buf[1], 4)].ljust(4, b"\0")  # MAVLink 2 trims zeros


def _pack_float_as(msg: Any, raw: bytes) -> Any:
    """`msg` (PARAM_VALUE or PARAM_SET, whose float comes first on the wire) packed with
    `raw` as that float's bytes, for the same reason as `_wire_float`."""
    pack = msg._pack

    def exact(mav: Any, crc_extra: int, payload: bytes, force_mavlink1: bool = False) -> Any:
        return pack(mav, crc_extra, raw + payload[4:], force_mavlink1=force_mavlink1)

    msg._pack = exact
    msg.param_value = struct.unpack("<f", raw)[0]
    return msg


@dataclass(frozen=True, kw_only=True)
class ParamRequestRead:
    """PARAM_REQUEST_READ: one parameter by name (`index` -1) or by index."""

    name: str
    index: int = -1


@dataclass(frozen=True, kw_only=True)
class ParamRequestList:
    """PARAM_REQUEST_LIST: every parameter, as PARAM_VALUEs with their index and count."""


@dataclass(frozen=True, kw_only=True)
class ParamSet:
    """PARAM_SET: write `value`; the vehicle answers with PARAM_VALUE, what it stored."""

    name: str
    value: float
    param_type: int  # MAV_PARAM_TYPE, the vehicle's for this name


ParamRequest = ParamRequestRead | ParamRequestList | ParamSet

VehicleRequest = Command | SetMode | MissionSetCurrent | ParamRequest


@dataclass(frozen=True, kw_only=True)
class ParamValue:
    """PARAM_VALUE: a parameter's value as the vehicle holds it. `index` is -1 for a value
    that is not part of a list (ArduPilot's answers to a set or to a read by name)."""

    name: str
    value: float
    param_type: int  # MAV_PARAM_TYPE
    count: int  # parameters the vehicle has
    index: int


class Report(Protocol):
    """A message only the vehicle sends and we never decode (its telemetry, command acks,
    status texts: flightsim/sitl/telemetry.py), packed by itself with this link's pymavlink
    encoder, so that the vehicle side sends it without this module knowing it."""

    def encode(self, mav: Any, target: tuple[int, int]) -> Any:
        """The pymavlink message for `mav` (a `MAVLink` encoder), addressed to `target`."""
        ...


@dataclass(frozen=True, kw_only=True)
class Received:
    """A message and who sent it (the vehicle side serves several ground stations)."""

    message: MissionMessage | VehicleRequest
    system_id: int
    component_id: int

    @property
    def sender(self) -> tuple[int, int]:
        return (self.system_id, self.component_id)


class Link(Protocol):
    """What the mission protocol needs from a link; tests wrap it (lossy, logging, ...)."""

    @property
    def clock(self) -> Clock:
        """The clock its deadlines are in: monotonic time, or a test's simulated time."""
        ...

    def send(self, message: MissionMessage) -> None: ...

    def receive(self, deadline: float) -> MissionMessage | None:
        """The next mission message from the peer, or None once `clock.now()` reaches
        `deadline`."""
        ...


class MavState(IntEnum):
    """MAV_STATE: a heartbeat's system_status."""

    UNINIT = mavlink.MAV_STATE_UNINIT
    BOOT = mavlink.MAV_STATE_BOOT
    CALIBRATING = mavlink.MAV_STATE_CALIBRATING
    STANDBY = mavlink.MAV_STATE_STANDBY
    ACTIVE = mavlink.MAV_STATE_ACTIVE
    CRITICAL = mavlink.MAV_STATE_CRITICAL
    EMERGENCY = mavlink.MAV_STATE_EMERGENCY
    POWEROFF = mavlink.MAV_STATE_POWEROFF
    FLIGHT_TERMINATION = mavlink.MAV_STATE_FLIGHT_TERMINATION


# The states of a vehicle that is not up: ArduPlane says CALIBRATING while it initialises
# (GCS_MAVLINK_Plane::vehicle_system_status), ArduCopter BOOT, and PX4 POWEROFF while it
# shuts down (streams/HEARTBEAT.hpp). UNINIT is not among them: MAVLink calls it "state
# unknown", and components that never set a state send it (MAVSDK's autopilot does).
# CRITICAL and EMERGENCY are up: ArduPlane on a bench without RC reports a failsafe.
STARTING_STATES = frozenset({MavState.BOOT, MavState.CALIBRATING, MavState.POWEROFF})


def mav_state_name(state: int) -> str:
    """MAV_STATE by name without its prefix, e.g. 1 -> 'BOOT'."""
    entry = mavlink.enums["MAV_STATE"].get(state)
    name = entry.name if entry is not None and entry.name else f"MAV_STATE({state})"
    return name.removeprefix("MAV_STATE_")


@dataclass(frozen=True, kw_only=True)
class Peer:
    """Who answered the heartbeat wait, and what its latest heartbeat says of its state:
    `system_status` (a MAV_STATE) since `status_since` (the link's clock), and the state
    before that one (None until it changes)."""

    system_id: int
    component_id: int
    mav_type: int = 0
    autopilot: int = 0
    system_status: int = MavState.UNINIT
    status_since: float = 0.0
    previous_status: int | None = None

    @property
    def firmware_hint(self) -> str | None:
        """'ardupilot' or 'px4' when the heartbeat says so, None for anything else."""
        names: dict[int, str] = {MavAutopilot.ARDUPILOTMEGA: "ardupilot", MavAutopilot.PX4: "px4"}
        return names.get(self.autopilot)

    @property
    def starting(self) -> bool:
        """Whether its heartbeat says it is not up yet (BOOT, CALIBRATING, POWEROFF)."""
        return self.system_status in STARTING_STATES

    @property
    def status_name(self) -> str:
        return mav_state_name(self.system_status)

    def with_status(self, system_status: int, now: float) -> Peer:
        """The same peer after a heartbeat with `system_status` at `now`."""
        if system_status == self.system_status:
            return self
        return replace(
            self,
            system_status=system_status,
            status_since=now,
            previous_status=self.system_status,
        )


@dataclass(kw_only=True)
class LinkStats:
    """Counters a user can read when a link misbehaves."""

    sent: int = 0
    received: int = 0
    duplicates_dropped: int = 0
    bad_signature: int = 0
    bad_data: int = 0
    signed: int = 0  # messages that came signed (MAVLink 2 incompat flag), keyed or not


# ---------------------------------------------------------------------------------------
# Item encoding: the one place the MISSION_ITEM_INT integer fields are defined.


def _scaled(value_deg: float, frame: int, what: str) -> int:
    # QGroundControl's convention: MAV_FRAME_MISSION carries plain integers, every other
    # frame degrees * 1e7. NaN (an unused position) travels as 0.
    if math.isnan(value_deg):
        return 0
    if math.isinf(value_deg):
        raise ValueError(f"{what} {value_deg!r} does not fit MISSION_ITEM_INT in frame {frame}")
    raw = round(value_deg) if frame == MavFrame.MISSION else round(value_deg * 1e7)
    if not _INT32[0] <= raw <= _INT32[1]:
        raise ValueError(f"{what} {value_deg!r} does not fit MISSION_ITEM_INT in frame {frame}")
    return raw


def _unscaled(raw: int, frame: int) -> float:
    return float(raw) if frame == MavFrame.MISSION else raw / 1e7


def _item_from_float(msg: Any) -> MissionItem:
    """MISSION_ITEM: x/y are degrees as float32 (or plain numbers in MAV_FRAME_MISSION)."""
    return MissionItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        latitude_deg=float(msg.x),
        longitude_deg=float(msg.y),
        altitude_m=float(msg.z),
        autocontinue=bool(msg.autocontinue),
        current=bool(msg.current),
    )


def _f32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def item_fields(item: MissionItem) -> dict[str, Any]:
    """The MISSION_ITEM_INT fields of `item` (without targets and mission_type).

    Raises ValueError for an item the message cannot carry.
    """
    for name in ("seq", "frame", "command"):
        value = getattr(item, name)
        limit = 255 if name == "frame" else 65535
        if not 0 <= value <= limit:
            raise ValueError(f"{name} {value} is outside 0..{limit}")
    for name in ("param1", "param2", "param3", "param4", "altitude_m"):
        value = getattr(item, name)
        # MISSION_ITEM_INT carries them as float32: 1e39 cannot go (pymavlink's struct.pack
        # would fail mid-transfer), inf means nothing to a vehicle. NaN is "unchanged".
        if math.isinf(value) or (math.isfinite(value) and abs(value) > FLOAT32_MAX):
            raise ValueError(
                f"{name} {value!r} is not a float32 MISSION_ITEM_INT can carry "
                f"(finite, at most {FLOAT32_MAX:.7g} either way)"
            )
    return {
        "seq": item.seq,
        "frame": item.frame,
        "command": item.command,
        "current": int(item.current),
        "autocontinue": int(item.autocontinue),
        "param1": item.param1,
        "param2": item.param2,
        "param3": item.param3,
        "param4": item.param4,
        "x": _scaled(item.latitude_deg, item.frame, "latitude_deg"),
        "y": _scaled(item.longitude_deg, item.frame, "longitude_deg"),
        "z": item.altitude_m,
    }


def item_from_fields(fields: Any) -> MissionItem:
    """A MissionItem from anything with MISSION_ITEM_INT's attribute names."""
    return MissionItem(
        seq=int(fields.seq),
        frame=int(fields.frame),
        command=int(fields.command),
        param1=float(fields.param1),
        param2=float(fields.param2),
        param3=float(fields.param3),
        param4=float(fields.param4),
        latitude_deg=_unscaled(int(fields.x), int(fields.frame)),
        longitude_deg=_unscaled(int(fields.y), int(fields.frame)),
        altitude_m=float(fields.z),
        autocontinue=bool(fields.autocontinue),
        current=bool(fields.current),
    )


@dataclass(frozen=True)
class _Fields:
    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float


def over_the_wire(item: MissionItem) -> MissionItem:
    """`item` as a vehicle stores it after MISSION_ITEM_INT: float32 params and z,
    positions rounded to 1e-7 degrees. What verify compares a download against."""
    f = item_fields(item)
    for name in ("param1", "param2", "param3", "param4", "z"):
        f[name] = _f32(f[name])
    return item_from_fields(_Fields(**f))


# ---------------------------------------------------------------------------------------
# Connection URLs: parsed here so that pymavlink's factory never guesses (it opens an
# existing file path as a log to replay, and anything with a colon as UDP). Both MAVSDK's
# spellings (`udp://:14540`) and pymavlink's (`udpin:0.0.0.0:14540`) are taken.

# MAVSDK's `scheme://`: which of our schemes each is. `udp://` listens, as it does in
# MAVSDK (where it is the older name of `udpin://`); `tcp://` connects (`tcpout://`).
_MAVSDK_SCHEMES = {
    "udp": "udpin",
    "udpin": "udpin",
    "udpout": "udpout",
    "tcp": "tcp",
    "tcpout": "tcp",
    "tcpin": "tcpin",
}
# pymavlink's `scheme:`; its `udp:` listens too.
_PYMAVLINK_SCHEMES = {
    "udpin": "udpin",
    "udp": "udpin",
    "udpout": "udpout",
    "tcp": "tcp",
    "tcpin": "tcpin",
}
_SERIAL_SCHEMES = {"serial": False, "serial_flowcontrol": True}  # -> hardware flow control
_LISTENING = frozenset({"udpin", "tcpin"})  # an empty host is every interface
_HOSTPORT = re.compile(r"^(?P<host>[A-Za-z0-9._-]*):(?P<port>\d{1,5})$")
_SERIAL_DEVICE = re.compile(r"^(/\S+|COM\d+)$")
DEFAULT_BAUD = 57600
URL_FORMS = (
    "udp://[HOST]:PORT, udpin://[HOST]:PORT, udpout://HOST:PORT, tcp://HOST:PORT, "
    "tcpin://[HOST]:PORT, serial://DEVICE[:BAUD] (MAVSDK), or udpin:HOST:PORT, "
    "udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, DEVICE[,BAUD] (pymavlink)"
)


@dataclass(frozen=True, kw_only=True)
class Endpoint:
    """Where a link goes. `str()` is pymavlink's spelling of it."""

    scheme: str  # udpin, udpout, tcp, tcpin, serial
    address: str  # host:port, or the serial device
    baud: int = DEFAULT_BAUD
    flow_control: bool = False  # serial only: RTS/CTS

    @property
    def listens(self) -> bool:
        """True when we wait for the peer to send first (udpin, tcpin)."""
        return self.scheme in _LISTENING

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"{self.address},{self.baud}"
        return f"{self.scheme}:{self.address}"


def _bad_url(url: str, expected: str) -> BadConnection:
    return BadConnection(f"expected {expected}, found {url!r}", field="--connect")


def _host_port(url: str, scheme: str, rest: str, form: str) -> Endpoint:
    match = _HOSTPORT.match(rest)
    if not match and rest.startswith("["):
        raise _bad_url(url, f"{form} with an IPv4 address or a name (pymavlink has no IPv6)")
    if not match:
        raise _bad_url(url, form)
    port = int(match["port"])
    if not 0 < port < 65536:
        raise _bad_url(url, f"{form} with a port in 1..65535")
    host = match["host"] or ("0.0.0.0" if scheme in _LISTENING else "")
    if not host:
        raise _bad_url(url, f"{form} (the host to send to or connect to)")
    return Endpoint(scheme=scheme, address=f"{host}:{port}")


def _serial(url: str, device: str, baud: str, form: str, *, flow_control: bool = False) -> Endpoint:
    baud_ok = baud == "" or (baud.isdigit() and int(baud) > 0)
    if not _SERIAL_DEVICE.match(device) or not baud_ok:
        raise _bad_url(url, form)
    return Endpoint(
        scheme="serial",
        address=device,
        baud=int(baud) if baud else DEFAULT_BAUD,
        flow_control=flow_control,
    )


def parse_url(url: str) -> Endpoint:
    """A connection URL in MAVSDK's spelling (`udp://:14540`, `udpin://HOST:PORT`,
    `udpout://HOST:PORT`, `tcp://HOST:PORT`, `tcpin://HOST:PORT`,
    `serial:///dev/ttyUSB0:57600`) or pymavlink's (`udpin:HOST:PORT`, `udpout:HOST:PORT`,
    `udp:` = udpin, `tcp:HOST:PORT`, `tcpin:HOST:PORT`, `/dev/ttyUSB0,57600`). A listening
    URL without a host listens on every interface. Raises `BadConnection` (bad input, exit 2)
    naming what was expected."""
    scheme, sep, rest = url.partition("://")
    if sep:
        if scheme in _MAVSDK_SCHEMES:
            ours = _MAVSDK_SCHEMES[scheme]
            host = "[HOST]" if ours in _LISTENING else "HOST"
            return _host_port(url, ours, rest, f"{scheme}://{host}:PORT")
        if scheme in _SERIAL_SCHEMES:
            device, colon, baud = rest.rpartition(":")
            if not colon or not baud.isdigit():
                device, baud = rest, ""
            form = f"{scheme}://DEVICE[:BAUD], e.g. {scheme}:///dev/ttyUSB0:57600"
            return _serial(url, device, baud, form, flow_control=_SERIAL_SCHEMES[scheme])
        raise _bad_url(url, f"one of {URL_FORMS}")
    scheme, sep, rest = url.partition(":")
    if sep and scheme in _PYMAVLINK_SCHEMES:
        return _host_port(url, _PYMAVLINK_SCHEMES[scheme], rest, f"{scheme}:HOST:PORT")
    if url.startswith(("/", "COM")):
        device, _, baud = url.partition(",")
        return _serial(url, device, baud, "DEVICE[,BAUD], e.g. /dev/ttyUSB0,57600")
    raise _bad_url(url, f"one of {URL_FORMS}")


def resolve_host(endpoint: Endpoint) -> None:
    """Refuse (bad input) a URL whose host name does not resolve, before anything waits on
    it: pymavlink would resolve it at its first send, and the heartbeat wait would then
    time out with no word on why."""
    if endpoint.scheme == "serial":
        return
    host = endpoint.address.rpartition(":")[0]
    try:
        socket.getaddrinfo(host, None, socket.AF_INET)
    except (OSError, UnicodeError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise BadConnection(
            f"expected a host that resolves to an IPv4 address, found {host!r} ({reason})",
            field="--connect",
        ) from None


def signing_key(text: str) -> bytes:
    """A 32-byte MAVLink 2 signing key: 64 hex digits as they are, anything else hashed
    with SHA-256 as MAVProxy's `signing setup PASSPHRASE` and Mission Planner do."""
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    if not text:
        raise BadConnection("the signing key is empty", field="--signing-key")
    return hashlib.sha256(text.encode("utf-8")).digest()


def _mavlink2() -> Any:
    """The process-wide dialect module, switched to MAVLink 2 only if someone loaded
    MAVLink 1; any standard dialect (all, common, ardupilotmega) has the mission messages.
    Each connection keeps the module it was made with, so a later switch cannot reach it."""
    module = mavutil.mavlink
    if getattr(module, "WIRE_PROTOCOL_VERSION", "") != "2.0":
        os.environ["MAVLINK20"] = "1"
        mavutil.set_dialect(mavutil.current_dialect or DIALECT)
        module = mavutil.mavlink
    return module


# ---------------------------------------------------------------------------------------


class Tlog:
    """A telemetry log as QGroundControl and MAVProxy write them (`.tlog`): every message
    sent or received, each as an 8-byte big-endian timestamp (microseconds since the Unix
    epoch) followed by the message's bytes as they went over the wire.

    Each record goes to the file in one unbuffered write, so whatever happens to the
    session (a refusal, a timeout, a kill) the file holds whole records up to the last
    one written. A write that fails (a full disk) is cut back to the last whole record
    and ends the log, not the session: `error` then says why.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.records = 0
        self.error: str | None = None
        self._size = 0
        # A regular file or a new name, through the output door: a FIFO would block the
        # open for ever, a device take the log.
        self._fd: int | None = open_output_stream(self.path, field="--tlog")

    def write(self, packet: bytes) -> None:
        """Append `packet` (one MAVLink message's bytes), stamped now."""
        if self._fd is None:
            return
        record = struct.pack(">Q", time.time_ns() // 1000) + packet
        try:
            written = os.write(self._fd, record)
            if written != len(record):
                raise OSError(f"wrote {written} of {len(record)} bytes")
        except OSError as exc:
            self.error = (
                f"{self.path}: {exc.strerror or exc}; the log stops at record {self.records}"
            )
            log.warning("telemetry log %s", self.error)
            with contextlib.suppress(OSError):  # not every file can be cut (a device)
                os.ftruncate(self._fd, self._size)
            self.close()
            return
        self._size += written
        self.records += 1

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


@dataclass(kw_only=True)
class _PeerFilter:
    system_id: int | None = None
    component_id: int | None = None


class MavlinkLink:
    """A `Link` over a pymavlink connection.

    Sends our heartbeat once a second while in use (vehicles drop silent GCSs), drops
    duplicated datagrams and messages meant for other systems, and receives only from
    the peer once one is known: `wait_heartbeat` (GCS side) or the first mission message
    (`learn_peer`, vehicle side).
    """

    def __init__(
        self,
        url: str,
        *,
        system_id: int = GCS_SYSTEM_ID,
        component_id: int = GCS_COMPONENT_ID,
        mav_type: int = MavType.GCS,
        autopilot: int = MavAutopilot.INVALID,
        signing_key: bytes | None = None,
        learn_peer: bool = False,
        tlog: str | Path | None = None,
        clock: Clock = MONOTONIC,
    ) -> None:
        self.endpoint = parse_url(url)
        self.clock = clock  # every deadline given to this link is a time in it
        self.system_id = system_id
        self.component_id = component_id
        self._mav_type = mav_type
        self._autopilot = autopilot
        self._learn_peer = learn_peer
        self._peer = _PeerFilter()
        self._to: tuple[int, int] | None = None  # the target of the message being sent
        self.peer: Peer | None = None
        self.stats = LinkStats()
        self._last_packet: dict[tuple[int, int], bytes] = {}
        self._next_heartbeat = 0.0
        # base_mode, custom_mode, system_status of our heartbeat; a vehicle updates them.
        self.heartbeat_state = (0, 0, mavlink.MAV_STATE_ACTIVE)
        self._boot = self.clock.now()
        self._dialect = _mavlink2()
        # Opened first, so a bad path is refused before anything goes out.
        self.tlog = Tlog(tlog) if tlog is not None else None
        try:
            self._conn = self._open()
        except BaseException:
            if self.tlog is not None:
                self.tlog.close()
            raise
        if signing_key is not None:
            if len(signing_key) != 32:
                raise BadConnection("a signing key is 32 bytes", field="--signing-key")
            # No allow_unsigned_callback: with a key, unsigned or wrongly signed messages
            # are rejected, which is the point of asking for signing.
            self._conn.setup_signing(signing_key, sign_outgoing=True)
        self.signing = signing_key is not None

    def _open(self) -> Any:
        ep = self.endpoint
        kwargs = {"source_system": self.system_id, "source_component": self.component_id}
        log.debug("opening %s as system %d component %d", ep, self.system_id, self.component_id)
        try:
            if ep.scheme == "serial":
                if not Path(ep.address).exists() and not ep.address.startswith("COM"):
                    raise BadConnection(f"no serial device {ep.address}", field="--connect")
                conn = mavutil.mavserial(ep.address, baud=ep.baud, **kwargs)
                if ep.flow_control:
                    conn.port.rtscts = True  # pyserial's; mavserial has no argument for it
                return conn
            if ep.scheme in ("udpin", "udpout"):
                return mavutil.mavudp(ep.address, input=ep.scheme == "udpin", **kwargs)
            if ep.scheme == "tcp":
                return mavutil.mavtcp(ep.address, retries=1, **kwargs)
            return mavutil.mavtcpin(ep.address, **kwargs)
        except BadConnection:
            raise
        except Exception as exc:  # pymavlink raises bare Exceptions and OSErrors alike
            raise BadConnection(f"cannot open {ep}: {exc}", field="--connect") from exc

    def close(self) -> None:
        self._conn.close()
        if self.tlog is not None:
            self.tlog.close()

    def __enter__(self) -> MavlinkLink:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # -- sending ---------------------------------------------------------------------

    def _targets(self) -> tuple[int, int]:
        if self._to is not None:
            return self._to
        return (self._peer.system_id or 0, self._peer.component_id or 0)

    def _write(self, msg: Any) -> None:
        if self.endpoint.scheme == "udpin" and not getattr(self._conn, "clients", True):
            # Listening, and nobody has sent to us yet: pymavlink would drop it unsent.
            log.debug("not sent (no peer has sent to %s yet): %s", self.endpoint, msg)
            return
        try:
            self._conn.mav.send(msg)
        except OSError as exc:
            raise BadConnection(
                f"cannot send on {self.endpoint}: {exc}", field="--connect"
            ) from exc
        self.stats.sent += 1
        if self.tlog is not None:
            self.tlog.write(bytes(msg.get_msgbuf()))  # as packed by send(), signature and all
        if log.isEnabledFor(logging.DEBUG):
            log.debug("sent %s", msg)

    def heartbeat(self) -> None:
        base_mode, custom_mode, status = self.heartbeat_state
        self._write(
            self._conn.mav.heartbeat_encode(
                self._mav_type, self._autopilot, base_mode, custom_mode, status
            )
        )
        self._next_heartbeat = self.clock.now() + HEARTBEAT_PERIOD_S

    def _keep_alive(self) -> None:
        if self.clock.now() >= self._next_heartbeat:
            self.heartbeat()

    def send(self, message: MissionMessage | ParamRequest) -> None:
        self._keep_alive()
        if isinstance(message, ParamRequest):
            self._write(self._encode_param_request(message))
        else:
            self._write(self._encode(message))

    @property
    def param_c_cast(self) -> bool:
        """Whether integer parameters travel as their value in the float (ArduPilot's C
        cast) rather than as their bytes (the MAVLink default: PX4, MAVSDK): the
        vehicle's convention, so our own as a vehicle, else the peer's heartbeat's."""
        autopilot = self._autopilot
        if autopilot == MavAutopilot.INVALID and self.peer is not None:
            autopilot = self.peer.autopilot
        return autopilot == MavAutopilot.ARDUPILOTMEGA

    def _encode_param_request(self, message: ParamRequest) -> Any:
        mav = self._conn.mav
        ts, tc = self._targets()
        match message:
            case ParamRequestRead(name=name, index=index):
                param_id = _param_id(name) if index < 0 else name.encode("ascii")[:PARAM_ID_LEN]
                return mav.param_request_read_encode(ts, tc, param_id, index)
            case ParamRequestList():
                return mav.param_request_list_encode(ts, tc)
            case ParamSet(name=name, value=value, param_type=param_type):
                raw = param_to_wire(value, param_type, c_cast=self.param_c_cast)
                msg = mav.param_set_encode(ts, tc, _param_id(name), 0.0, param_type)
                return _pack_float_as(msg, raw)
        raise TypeError(f"not a parameter request: {message!r}")

    def send_to(
        self, message: MissionMessage | ParamValue | Report, target: tuple[int, int] = (0, 0)
    ) -> None:
        """Send `message` addressed to `target` (system, component); (0, 0) broadcasts."""
        self._keep_alive()
        self._to = target
        try:
            if isinstance(message, MissionMessage):
                encoded = self._encode(message)
            elif isinstance(message, ParamValue):
                encoded = self._encode_param_value(message)
            else:
                encoded = message.encode(self._conn.mav, target)
        finally:
            self._to = None
        self._write(encoded)

    def _encode_param_value(self, pv: ParamValue) -> Any:
        raw = param_to_wire(pv.value, pv.param_type, c_cast=self.param_c_cast)
        index = pv.index if pv.index >= 0 else 0xFFFF  # -1 as ArduPilot sends it
        msg = self._conn.mav.param_value_encode(
            _param_id(pv.name), 0.0, pv.param_type, pv.count, index
        )
        return _pack_float_as(msg, raw)

    def _encode(self, message: MissionMessage) -> Any:
        mav = self._conn.mav
        ts, tc = self._targets()
        match message:
            case MissionCount(count=count, mission_type=mt):
                return mav.mission_count_encode(ts, tc, count, mission_type=mt)
            case MissionRequest(seq=seq, mission_type=mt, legacy=False):
                return mav.mission_request_int_encode(ts, tc, seq, mission_type=mt)
            case MissionRequest(seq=seq, mission_type=mt, legacy=True):
                return mav.mission_request_encode(ts, tc, seq, mission_type=mt)
            case MissionItemMessage(item=item, mission_type=mt):
                return mav.mission_item_int_encode(ts, tc, mission_type=mt, **item_fields(item))
            case MissionAck(result=result, mission_type=mt):
                return mav.mission_ack_encode(ts, tc, result, mission_type=mt)
            case MissionRequestList(mission_type=mt):
                return mav.mission_request_list_encode(ts, tc, mission_type=mt)
            case MissionClearAll(mission_type=mt):
                return mav.mission_clear_all_encode(ts, tc, mission_type=mt)
        raise TypeError(f"not a mission message: {message!r}")

    # -- receiving -------------------------------------------------------------------

    def _raw(self, deadline: float) -> Any | None:
        """The next well-formed pymavlink message, or None at the deadline.

        Our own loop rather than `recv_match(timeout=)`, whose timeout restarts and
        whose blocking select ignores the caller's deadline.
        """
        while True:
            self._keep_alive()
            try:
                msg = self._conn.recv_msg()
            except Exception:  # pymavlink raises on some malformed packets; skip them
                self.stats.bad_data += 1
                continue
            if msg is None:
                now = self.clock.now()
                if now >= deadline:
                    return None
                wait = min(deadline, self._next_heartbeat) - now
                self._select(max(wait, 0.0))
                continue
            self.stats.received += 1
            if msg.get_type() == "BAD_DATA":
                reason = str(getattr(msg, "reason", ""))
                if "signature" in reason.lower():
                    self.stats.bad_signature += 1
                else:
                    self.stats.bad_data += 1
                log.debug("dropped unreadable data: %s", reason or "bad checksum")
                continue
            key = (msg.get_srcSystem(), msg.get_srcComponent())
            buf = bytes(msg.get_msgbuf())
            if buf[:1] == b"\xfd" and len(buf) > 2 and buf[2] & mavlink.MAVLINK_IFLAG_SIGNED:
                self.stats.signed += 1
            if self.tlog is not None:
                self.tlog.write(buf)  # everything that arrived, repeats and strays too
            if log.isEnabledFor(logging.DEBUG):
                log.debug("received %s from %d/%d", msg, *key)
            # A radio or relay may deliver one datagram twice; MAVLink's sequence byte
            # (inside the buffer) tells a repeat from a new message with equal content.
            if self._last_packet.get(key) == buf:
                self.stats.duplicates_dropped += 1
                log.debug("dropped a repeat of the last message from %d/%d", *key)
                continue
            self._last_packet[key] = buf
            if self.peer is not None and msg.get_type() == "HEARTBEAT":
                self._note_heartbeat(msg, key)
            return msg

    def _note_heartbeat(self, msg: Any, sender: tuple[int, int]) -> None:
        # Every reader goes through _raw, so the peer's state stays current during a
        # transfer, a parameter read or a wait alike.
        peer = self.peer
        if peer is None or sender != (peer.system_id, peer.component_id):
            return
        updated = peer.with_status(int(msg.system_status), self.clock.now())
        if updated is not peer:
            log.info(
                "the vehicle's heartbeat says %s (was %s)",
                updated.status_name,
                mav_state_name(peer.system_status),
            )
            self.peer = updated

    def _select(self, timeout_s: float) -> None:
        fd = getattr(self._conn, "fd", None)
        if fd is None:
            port = getattr(self._conn, "port", None)
            fd = port.fileno() if port is not None and hasattr(port, "fileno") else None
        if fd is None:
            self.clock.sleep(min(timeout_s, 0.01))
            return
        try:
            select.select([fd], [], [], timeout_s)
        except (OSError, ValueError):
            self.clock.sleep(min(timeout_s, 0.01))

    def signing_hint(self) -> str | None:
        """The likely cause of a vehicle that sent its heartbeat and then ignored us, when
        signing explains it: it signs and we do not (so it most likely drops our unsigned
        messages), or we sign and its messages fail our check."""
        if not self.signing and self.stats.signed:
            return (
                f"the vehicle signs its messages ({self.stats.signed} signed) and we do not: "
                "it most likely ignores our unsigned ones; give its key with --signing-key"
            )
        if self.signing and self.stats.bad_signature:
            return (
                f"{self.stats.bad_signature} messages had a missing or wrong signature: the "
                "vehicle signs with another key, or not at all; check --signing-key"
            )
        return None

    def wait_heartbeat(
        self,
        timeout_s: float,
        *,
        system_id: int | None = None,
        component_id: int | None = None,
    ) -> Peer:
        """Wait for a vehicle's heartbeat (from `system_id`/`component_id` when given) and
        address everything after it to that vehicle."""
        deadline = self.clock.now() + timeout_s
        who = "a vehicle" if system_id is None else f"system {system_id}"
        log.info("waiting up to %g s for a heartbeat from %s on %s", timeout_s, who, self.endpoint)
        self.heartbeat()
        while True:
            msg = self._raw(deadline)
            if msg is None:
                hint = ""
                if self.stats.bad_signature:
                    hint = (
                        f"; {self.stats.bad_signature} messages had a missing or wrong "
                        "signature: check --signing-key"
                    )
                elif self.stats.bad_data:
                    hint = f"; {self.stats.bad_data} unreadable packets: check the baud rate"
                elif not self.stats.received and self.endpoint.listens:
                    hint = "; nothing arrived there: is the vehicle sending to this port?"
                elif not self.stats.received:
                    hint = "; nothing came back: is the vehicle listening at that address?"
                raise NoHeartbeat(
                    f"no heartbeat from {who} on {self.endpoint} within {timeout_s:g} s{hint}"
                )
            if msg.get_type() != "HEARTBEAT" or msg.type == MavType.GCS:
                continue
            if msg.autopilot == MavAutopilot.INVALID:
                continue  # a camera, gimbal or other non-autopilot component
            if system_id is not None and msg.get_srcSystem() != system_id:
                continue
            if component_id is not None and msg.get_srcComponent() != component_id:
                continue
            self.peer = Peer(
                system_id=msg.get_srcSystem(),
                component_id=msg.get_srcComponent(),
                mav_type=msg.type,
                autopilot=msg.autopilot,
                system_status=int(msg.system_status),
                status_since=self.clock.now(),
            )
            self._peer = _PeerFilter(
                system_id=self.peer.system_id, component_id=self.peer.component_id
            )
            log.info(
                "heartbeat from system %d component %d (%s, %s)",
                self.peer.system_id,
                self.peer.component_id,
                mav_type_name(msg.type),
                autopilot_name(msg.autopilot),
            )
            return self.peer

    def receive(self, deadline: float) -> MissionMessage | None:
        while True:
            msg = self._raw(deadline)
            if msg is None:
                return None
            decoded = self._decode(msg)
            if decoded is None:
                continue
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.system_id):
                continue
            if getattr(msg, "target_component", 0) not in (0, self.component_id):
                # Another ground station's answer: several share system 255 on one vehicle.
                continue
            if self._peer.system_id is None:
                if not self._learn_peer:
                    continue
                self._peer = _PeerFilter(system_id=src[0], component_id=src[1])
            elif self._learn_peer and src != (self._peer.system_id, self._peer.component_id):
                # A vehicle serves whoever starts a transaction; answer the latest sender.
                self._peer = _PeerFilter(system_id=src[0], component_id=src[1])
            elif src != (self._peer.system_id, self._peer.component_id):
                continue
            return decoded

    def receive_from(self, deadline: float) -> Received | None:
        """The next mission message or vehicle request addressed to us (or broadcast),
        with its sender; None once `self.clock.now()` reaches `deadline`. For the vehicle
        side, which answers every ground station and tells them apart."""
        while True:
            msg = self._raw(deadline)
            if msg is None:
                return None
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if src == (self.system_id, self.component_id):
                continue  # our own message, echoed by a relay
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.system_id):
                continue
            target_component = getattr(msg, "target_component", 0)
            if target_component not in (0, self.component_id):
                continue
            decoded = self._decode(msg) or self._decode_request(msg)
            if decoded is not None:
                return Received(message=decoded, system_id=src[0], component_id=src[1])

    def receive_param(self, deadline: float) -> ParamValue | None:
        """The next PARAM_VALUE from the peer (the vehicle whose heartbeat we waited for),
        or None once `self.clock.now()` reaches `deadline`. Mission messages arriving
        meanwhile are dropped, as `receive` drops parameters: one protocol at a time."""
        while True:
            msg = self._raw(deadline)
            if msg is None:
                return None
            if msg.get_type() != "PARAM_VALUE":
                continue
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if src != (self._peer.system_id, self._peer.component_id):
                continue  # another component's parameters (a gimbal, a camera) or no peer
            return self._decode_param_value(msg)

    def _decode_param_value(self, msg: Any) -> ParamValue:
        return ParamValue(
            name=str(msg.param_id),
            value=param_from_wire(_wire_float(msg), msg.param_type, c_cast=self.param_c_cast),
            param_type=int(msg.param_type),
            count=int(msg.param_count),
            index=-1 if msg.param_index == 0xFFFF else int(msg.param_index),
        )

    def _decode_request(self, msg: Any) -> VehicleRequest | None:
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_READ":
            return ParamRequestRead(name=str(msg.param_id), index=int(msg.param_index))
        if kind == "PARAM_REQUEST_LIST":
            return ParamRequestList()
        if kind == "PARAM_SET":
            value = param_from_wire(_wire_float(msg), msg.param_type, c_cast=self.param_c_cast)
            return ParamSet(name=str(msg.param_id), value=value, param_type=int(msg.param_type))
        if kind == "COMMAND_LONG":
            params = (
                float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
                float(msg.param5), float(msg.param6), float(msg.param7),
            )  # fmt: skip
            return Command(command=msg.command, params=params, confirmation=msg.confirmation)
        if kind == "COMMAND_INT":
            params = (
                float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
                msg.x / 1e7, msg.y / 1e7, float(msg.z),
            )  # fmt: skip
            return Command(command=msg.command, params=params, frame=msg.frame)
        if kind == "SET_MODE":
            return SetMode(base_mode=msg.base_mode, custom_mode=msg.custom_mode)
        if kind == "MISSION_SET_CURRENT":
            return MissionSetCurrent(seq=msg.seq)
        return None

    def _decode(self, msg: Any) -> MissionMessage | None:
        kind = msg.get_type()
        mt = int(getattr(msg, "mission_type", MissionType.MISSION))  # absent in MAVLink 1
        if kind == "MISSION_COUNT":
            return MissionCount(count=msg.count, mission_type=mt)
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return MissionRequest(seq=msg.seq, mission_type=mt, legacy=kind == "MISSION_REQUEST")
        if kind == "MISSION_ITEM_INT":
            return MissionItemMessage(item=item_from_fields(msg), mission_type=mt)
        if kind == "MISSION_ITEM":  # deprecated float form (old ground stations)
            return MissionItemMessage(item=_item_from_float(msg), mission_type=mt)
        if kind == "MISSION_ACK":
            return MissionAck(result=msg.type, mission_type=mt)
        if kind == "MISSION_REQUEST_LIST":
            return MissionRequestList(mission_type=mt)
        if kind == "MISSION_CLEAR_ALL":
            return MissionClearAll(mission_type=mt)
        return None
