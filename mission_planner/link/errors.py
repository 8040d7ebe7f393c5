"""Every error of the link, in one place: each carries a `Result`, a closed set of causes
(as MAVSDK's `MissionRaw::Result` does), so a caller can branch on what went wrong
without parsing a message. They derive from the tool's kinds (`mission_planner.errors`):
a failed or refused operation is a `LinkError` (exit 1); a bad URL or a geofence the
firmware cannot store is an `InputError` (exit 2), refused before anything is sent.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from enum import StrEnum
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as _dialect  # enum values only

from mission_planner.errors import InputError, LinkError
from mission_planner.mission.model import command_name

if TYPE_CHECKING:
    from mission_planner.link.clock import Timing
    from mission_planner.mission.model import MissionItem
    from mission_planner.mission.params import ParamFinding


class Result(StrEnum):
    """Why a link operation failed: one value per cause, and no other."""

    ERROR = "error"  # the operation failed for a reason named in its message
    CONNECTION_ERROR = "connection_error"  # the link cannot be opened or written
    NO_SYSTEM = "no_system"  # no vehicle's heartbeat came
    TIMEOUT = "timeout"  # the vehicle fell silent within the retry budget
    CANCELLED = "cancelled"  # the vehicle gave a transfer up (MAV_MISSION_OPERATION_CANCELLED)
    BUSY = "busy"  # the vehicle stayed in a starting-up state
    DENIED = "denied"  # MAV_MISSION_DENIED: another station's upload, or none taken now
    NO_SPACE = "no_space"  # the vehicle (or its fence storage) cannot hold the list
    UNSUPPORTED = "unsupported"  # the vehicle keeps no such list, or has no such protocol
    UNSUPPORTED_FRAME = "unsupported_frame"  # MAV_MISSION_UNSUPPORTED_FRAME
    INVALID_ARGUMENT = "invalid_argument"  # an item (or fence) the vehicle refuses
    REFUSED = "refused"  # MAV_MISSION_ERROR: refused without a reason
    PROTOCOL_ERROR = "protocol_error"  # the vehicle broke the protocol, or sent a bad list
    VERIFY_MISMATCH = "verify_mismatch"  # the read-back differs from what was uploaded
    NO_MISSION = "no_mission"  # the vehicle holds no mission to download
    PARAM_NOT_FOUND = "param_not_found"
    PARAM_REJECTED = "param_rejected"  # the vehicle stored another value than the one set
    PARAM_CHECK_FAILED = "param_check_failed"  # its parameters do not fit the mission


def _mission_result(name: str) -> int:
    return int(getattr(_dialect, f"MAV_MISSION_{name}"))


# What each error MISSION_ACK means, as a `Result`.
_ACK_RESULTS: dict[int, Result] = {
    _mission_result("ERROR"): Result.REFUSED,
    _mission_result("UNSUPPORTED_FRAME"): Result.UNSUPPORTED_FRAME,
    _mission_result("UNSUPPORTED"): Result.UNSUPPORTED,
    _mission_result("NO_SPACE"): Result.NO_SPACE,
    _mission_result("INVALID_SEQUENCE"): Result.PROTOCOL_ERROR,
    _mission_result("DENIED"): Result.DENIED,
    _mission_result("OPERATION_CANCELLED"): Result.CANCELLED,
}
_NO_SPACE = _mission_result("NO_SPACE")
_DENIED = _mission_result("DENIED")
_CANCELLED = _mission_result("OPERATION_CANCELLED")


def mission_result_name(code: int) -> str:
    """MAV_MISSION_RESULT by name, e.g. 4 -> 'MAV_MISSION_NO_SPACE'."""
    entry = _dialect.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name if entry is not None and entry.name else f"MAV_MISSION_RESULT({code})"


def mission_result_description(code: int) -> str:
    entry = _dialect.enums["MAV_MISSION_RESULT"].get(code)
    return (entry.description or "").strip().rstrip(".") if entry is not None else ""


def list_name(mission_type: int) -> str:
    """A MAV_MISSION_TYPE for people: 'mission', 'geofence', 'rally points'."""
    names: dict[int, str] = {
        int(_dialect.MAV_MISSION_TYPE_FENCE): "geofence",
        int(_dialect.MAV_MISSION_TYPE_RALLY): "rally points",
        int(_dialect.MAV_MISSION_TYPE_ALL): "mission lists",
    }
    return names.get(mission_type, "mission")


class _Carrying:
    """The `result` every link error carries: its class's, unless the raiser names one
    (a wrapping error keeps the cause's)."""

    result: Result = Result.ERROR

    def __init__(
        self,
        message: str,
        *,
        result: Result | None = None,
        path: str | None = None,
        field: str | None = None,
    ) -> None:
        super().__init__(message, path=path, field=field)  # type: ignore[call-arg]
        if result is not None:
            self.result = result


# -- the connection --------------------------------------------------------------------


class BadConnection(_Carrying, InputError):
    """The connection cannot be opened or used (bad URL, missing device, refused port)."""

    result = Result.CONNECTION_ERROR


class NoHeartbeat(_Carrying, LinkError):
    """No vehicle answered on the link: a failed operation, not bad input."""

    result = Result.NO_SYSTEM


# -- the mission protocol --------------------------------------------------------------


class TransferError(_Carrying, LinkError):
    """An upload, download or clear that the vehicle refused or that did not complete."""


class TransferTimeout(TransferError):
    """The vehicle stopped answering within the retry budget."""

    result = Result.TIMEOUT


class UploadUnconfirmed(TransferTimeout):
    """Every item went out but no MISSION_ACK ACCEPTED came after the last one (it was lost,
    or came early, before every item was requested): only a read-back can tell whether the
    vehicle holds the list."""


class TransferCancelled(TransferTimeout):
    """The vehicle gave a transfer up (MAV_MISSION_OPERATION_CANCELLED). ArduPilot sends it
    only when an upload's items stopped coming (MissionItemProtocol::update, after 8 s),
    and it keeps no state for a download, so whenever it arrives (during our upload, or
    during the read-back that follows one whose last item or ACK was lost) it means
    messages were lost: retried like a timeout, never reported as a refusal."""

    result = Result.CANCELLED


class UploadCancelled(TransferCancelled):
    """The vehicle cancelled the upload in progress: an item it asked for did not come."""


class MissionRefused(TransferError):
    """The vehicle answered with an error MISSION_ACK; `mission_result` is its
    MAV_MISSION_RESULT, `result` what that means."""

    def __init__(
        self,
        mission_result: int,
        mission_type: int,
        *,
        during: str,
        count: int = 0,
        item: MissionItem | None = None,
    ) -> None:
        self.mission_result = mission_result
        self.result_name = mission_result_name(mission_result)
        self.mission_type = mission_type
        self.item = item  # the item the refusal answered (the last one sent), if any
        description = mission_result_description(mission_result)
        detail = f" ({description})" if description else ""
        what = list_name(mission_type)
        if mission_result == _NO_SPACE and count:
            detail += f": it has no room for {count} {what} items"
        if mission_result == _DENIED and during == "upload" and item is None:
            detail += ": another ground station is uploading to it, or it takes no uploads now"
        if mission_result == _DENIED and during == "download":
            detail += ": another ground station is uploading to it"
        at = ""
        if item is not None:
            name = command_name(item.command)
            at = f" at item {item.seq} ({name}; the MISSION_ACK came after seq {item.seq})"
        super().__init__(
            f"vehicle refused the {what} {during}{at}: {self.result_name}{detail}",
            result=_ACK_RESULTS.get(mission_result, Result.INVALID_ARGUMENT),
        )


def ack_failure(
    mission_result: int,
    mission_type: int,
    *,
    during: str,
    count: int = 0,
    item: MissionItem | None = None,
    received: int | None = None,
) -> TransferError:
    """What an error MISSION_ACK means, for every transfer in one place: the vehicle giving
    a transfer up (`TransferCancelled`, loss) or refusing it (`MissionRefused`).
    `received`: during an upload, how many items the vehicle had asked for."""
    if mission_result != _CANCELLED:
        return MissionRefused(mission_result, mission_type, during=during, count=count, item=item)
    what = list_name(mission_type)
    if during == "upload":
        return UploadCancelled(
            f"the vehicle cancelled the {what} upload after {received or 0} of {count} items "
            "(MAV_MISSION_OPERATION_CANCELLED: an item it asked for did not come in time)"
        )
    return TransferCancelled(
        f"the vehicle cancelled a {what} transfer during the {during} "
        "(MAV_MISSION_OPERATION_CANCELLED: it gave up an upload whose items or final "
        "messages were lost on the link)"
    )


class VehicleNotReady(TransferError):
    """The vehicle stayed in a starting-up state (its heartbeat's system_status) for the
    whole ready wait (`Timing.ready_wait_s`, `--wait`)."""

    result = Result.BUSY


class ProtocolViolation(TransferError):
    """The vehicle broke the protocol (asked for an item that does not exist, acknowledged
    a mission it had not fully received)."""

    result = Result.PROTOCOL_ERROR


class VerifyMismatch(TransferError):
    """The read-back differs from what was uploaded; `differences` lists how."""

    result = Result.VERIFY_MISMATCH

    def __init__(self, differences: Sequence[str], mission_type: int) -> None:
        self.differences = tuple(differences)
        shown = "; ".join(self.differences[:3])
        more = f" (and {len(self.differences) - 3} more)" if len(self.differences) > 3 else ""
        super().__init__(
            f"verify failed: the {list_name(mission_type)} read back from the vehicle "
            f"differs from the one uploaded: {shown}{more}"
        )


class FenceRefused(_Carrying, InputError):
    """A geofence the vehicle's firmware would refuse (a polygon of fewer than 3 vertices,
    more vertices than ArduPilot counts in a byte, more than its fence storage holds):
    refused before anything is sent, so the mission is not uploaded without its fence."""

    result = Result.INVALID_ARGUMENT


class MalformedFence(TransferError):
    """The geofence read back is not a list of whole polygons and circles (a vertex count
    that changes inside a polygon, a polygon cut short)."""

    result = Result.PROTOCOL_ERROR


# -- the parameter protocol ------------------------------------------------------------


class ParamError(TransferError):
    """A parameter read or set that failed, or a vehicle the mission cannot fly as it is."""


class NoParamProtocol(TransferTimeout):
    """Nothing answered any parameter request: the vehicle has no parameter protocol (or
    the link is dead)."""

    result = Result.UNSUPPORTED


class ParamUnanswered(TransferTimeout):
    """Names the vehicle neither answered by name nor can be shown to lack (its list could
    not be read): the link lost the answers. A link failure, not a missing parameter."""

    def __init__(
        self,
        names: Sequence[str],
        sent: Mapping[str, int],
        timing: Timing,
        *,
        why: str,
        received: int,
    ) -> None:
        self.names = tuple(names)
        shown = ", ".join(names[:5]) + (", ..." if len(names) > 5 else "")
        asked = max((sent.get(n, 0) for n in names), default=0)
        # Said as every give-up of a lossy link is (link.transfer): why, then the counts.
        super().__init__(
            f"the link lost messages: no answer for {shown} after {asked} requests by name "
            f"({timing.item_timeout_s:g} s apart), and the vehicle's parameter list, which "
            f"would tell whether it has them, did not arrive whole ({why}; by name: "
            f"{sum(sent.values())} messages sent, {received} received)"
        )


class ParamNotFound(ParamError):
    """The vehicle answers parameter requests but has no parameter of this name."""

    result = Result.PARAM_NOT_FOUND

    def __init__(self, name: str, *, detail: str = "") -> None:
        self.name = name
        super().__init__(f"the vehicle has no parameter {name}{detail}")


class ParamRejected(ParamError):
    """The vehicle's echo of a PARAM_SET holds another value than the one sent: it clamped,
    truncated or refused it. `stored` is what it holds."""

    result = Result.PARAM_REJECTED

    def __init__(
        self, name: str, requested: float, stored: float, *, asked: float | None = None
    ) -> None:
        self.name = name
        self.requested = requested  # as sent: the float32 of what was asked, or the integer
        self.stored = stored
        sent = "" if asked is None or asked == requested else f" (sent as {requested!r})"
        shown = param_number(requested if asked is None else asked)
        super().__init__(
            f"the vehicle did not store {name} = {shown}{sent}: it holds "
            f"{param_number(stored)} (clamped, truncated or refused)"
        )


class ParamCheckFailed(ParamError):
    """The vehicle's parameters do not meet what the mission needs; nothing was uploaded."""

    result = Result.PARAM_CHECK_FAILED

    def __init__(self, message: str, findings: Sequence[ParamFinding] = ()) -> None:
        self.findings = tuple(findings)
        super().__init__(message)


def param_number(value: float) -> str:
    """A parameter's value for people. 9 digits: every float32 reads back as itself, so
    asked and stored never look alike."""
    return str(int(value)) if float(value).is_integer() else f"{value:.9g}"
