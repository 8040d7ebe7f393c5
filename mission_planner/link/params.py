"""The MAVLink parameter protocol over a link, ground-station side: read parameters by
name, the whole list, set one confirmed by the vehicle's echo; and the upload's check of
the parameters a mission relies on (`check_params`, `apply` to set what fails).

Timing is the mission protocol's (`Timing`): a read is answered at once, as an item we
requested is, so it waits `item_timeout_s`; a set writes the vehicle's storage before it
answers, so it waits `timeout_s`. A read by name is sent again up to `retries` times; a
set, and a read of the list by index, up to `(retries + 1) * attempts` times in all (an
item's requests over a transfer's attempts), since on a lossy link that is what it takes.

ArduPilot (GCS_Param.cpp: `AP_Param::find` finds nothing, so nothing is queued) and older
PX4 releases answer nothing to a read or set of a name they lack; MAVSDK's ParamServer
neither. So silence is either a missing parameter or a lost answer, and only the
vehicle's whole list tells them apart: a name unanswered by name is looked for there
(`_settle`), and "the vehicle has no parameter X" is said only when the complete list
lacks it; a list that cannot be read either is `ParamUnanswered`, a link failure. (PX4's
current mavlink_parameters.cpp answers with PARAM_ERROR, DOES_NOT_EXIST, which is not read
here yet; the list settles it the same way.) What tells silence from a vehicle with no
parameter protocol is a read by index 0 sent alongside: any vehicle with parameters has a
first one. Silence to that as well raises `NoParamProtocol`.
"""

from __future__ import annotations

import logging
import math
import os
import struct
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from mission_planner.errors import InputError, UavplanError
from mission_planner.firmware import Firmware
from mission_planner.link.clock import Clock
from mission_planner.link.errors import (
    NoParamProtocol,
    ParamCheckFailed,
    ParamNotFound,
    ParamRejected,
    ParamUnanswered,
    TransferTimeout,
    param_number,
)
from mission_planner.link.mavlink import (
    PARAM_ID_LEN,
    ParamRequest,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamType,
    ParamValue,
    is_integer_param,
    param_to_wire,
    param_type_name,
)
from mission_planner.link.transfer import Timing
from mission_planner.mission.params import (
    ParamFinding,
    ParamNeed,
    check_vehicle_params,
    needs_from_param_file,
)

log = logging.getLogger(__name__)

Progress = Callable[[int, int], None]  # (parameters received, parameters in total)
# Reads in flight at once: ArduPilot queues 20 requests and answers 5 per loop, so a window
# of 10 is never dropped for space, and a dozen names cost one round trip, not twelve.
READ_WINDOW = 10


class ParamLink(Protocol):
    """What the parameter protocol needs from a link (`MavlinkLink` has it all)."""

    @property
    def clock(self) -> Clock:
        """The clock its deadlines are in."""
        ...

    def send(self, message: ParamRequest) -> None: ...

    def receive_param(self, deadline: float) -> ParamValue | None:
        """The next PARAM_VALUE from the vehicle, or None once `clock.now()` reaches
        `deadline`."""
        ...


# ---------------------------------------------------------------------------------------
# Reading and setting


def _check_name(name: str) -> str:
    if not name or len(name) > PARAM_ID_LEN or not name.isascii():
        raise InputError(
            f"expected a parameter name of 1 to {PARAM_ID_LEN} ASCII characters, "
            f"found {name!r:.40}",
            field="NAME",
        )
    return name


def read_values(link: ParamLink, names: Iterable[str], timing: Timing) -> dict[str, ParamValue]:
    """The vehicle's PARAM_VALUE for each of `names` it has (the names it lacks left out).

    Read by name first (`_read_by_name`); a name still unanswered then is settled by the
    vehicle's whole list (`_settle`): in it, its value; not in it, the vehicle lacks it.
    Raises `NoParamProtocol` when nothing at all answered, `ParamUnanswered` when the list
    could not be read either (a link that loses too much to tell).
    """
    wanted = list(dict.fromkeys(_check_name(n) for n in names))
    got, sent = _read_by_name(link, wanted, timing)
    unanswered = [n for n in wanted if n not in got]
    if unanswered:
        absent = _settle(link, unanswered, got, sent, timing)
        if absent:
            log.info("the vehicle has no parameter %s", ", ".join(absent))
    return got


def _read_by_name(
    link: ParamLink, wanted: Sequence[str], timing: Timing
) -> tuple[dict[str, ParamValue], dict[str, int]]:
    """What the vehicle answered to PARAM_REQUEST_READ by name, and how often each name
    was asked: up to `READ_WINDOW` at once, each re-sent up to `timing.retries` times
    `item_timeout_s` apart. Unanswered names are not settled here: ArduPilot and older
    PX4 answer nothing for a name they lack, so silence is either that or loss. Raises
    `NoParamProtocol` when nothing at all answered (the index-0 probe included)."""
    got: dict[str, ParamValue] = {}
    sent: dict[str, int] = dict.fromkeys(wanted, 0)
    if not wanted:
        return got, sent
    answered = False  # a PARAM_VALUE came: the vehicle has the protocol
    probes = 0
    while True:
        pending = [n for n in wanted if n not in got and sent[n] <= timing.retries]
        if not pending:
            break
        batch = pending[:READ_WINDOW]
        for name in batch:
            sent[name] += 1
            link.send(ParamRequestRead(name=name))
        if not answered:
            if probes > timing.retries:
                raise _no_protocol(wanted, timing)
            probes += 1
            link.send(ParamRequestRead(name="", index=0))
        deadline = link.clock.now() + timing.item_timeout_s
        while any(n not in got for n in batch):
            value = link.receive_param(deadline)
            if value is None:
                break
            answered = True
            if value.name in sent and value.name not in got:
                got[value.name] = value
        missing = [n for n in batch if n not in got]
        if missing:
            log.debug("no answer yet for %s", ", ".join(missing))
    if not answered:
        raise _no_protocol(wanted, timing)
    return got, sent


def _settle(
    link: ParamLink,
    names: Sequence[str],
    got: dict[str, ParamValue],
    sent: Mapping[str, int],
    timing: Timing,
) -> list[str]:
    """Settle `names`, unanswered by name, from the vehicle's whole list (`_read_list`):
    each listed one's value goes into `got`; the others are the names the vehicle lacks,
    returned. Only a complete list says so: when it cannot be read, `ParamUnanswered`."""
    log.info(
        "no answer for %s by name: reading the vehicle's parameter list to tell a "
        "parameter it lacks from a lost answer",
        ", ".join(names),
    )
    try:
        listed = {value.name: value for value in _read_list(link, timing).values()}
    except NoParamProtocol as exc:
        # It answered by name: it has the protocol, and lost (or ignored) the list.
        why = f"no answer to PARAM_REQUEST_LIST after {timing.retries + 1} requests"
        raise ParamUnanswered(names, sent, timing, why=why, received=len(got)) from exc
    except TransferTimeout as exc:
        raise ParamUnanswered(names, sent, timing, why=str(exc), received=len(got)) from exc
    absent = []
    for name in names:
        if name in listed:
            got[name] = listed[name]
        else:
            absent.append(name)
    return absent


def _no_protocol(names: Sequence[str], timing: Timing) -> NoParamProtocol:
    shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
    return NoParamProtocol(
        f"the vehicle answered no parameter request ({shown} by name, its first parameter "
        f"by index; {timing.retries} retries, {timing.item_timeout_s:g} s apart): it has no "
        "parameter protocol"
    )


def read_param(link: ParamLink, name: str, timing: Timing) -> float | None:
    """The vehicle's value of `name`, or None when it has no such parameter. Raises
    `NoParamProtocol` when the vehicle answers no parameter request at all,
    `ParamUnanswered` when the link lost every answer."""
    found = read_values(link, [name], timing).get(name)
    return None if found is None else found.value


def read_all(link: ParamLink, timing: Timing, progress: Progress | None = None) -> dict[str, float]:
    """Every parameter of the vehicle, in its index order (`_read_list`)."""
    log.info("reading every parameter")
    ordered = sorted(_read_list(link, timing, progress).items())
    return {value.name: value.value for _, value in ordered}


def _read_list(
    link: ParamLink, timing: Timing, progress: Progress | None = None
) -> dict[int, ParamValue]:
    """Every PARAM_VALUE of the vehicle, by index.

    PARAM_REQUEST_LIST (re-sent while nothing comes back); the vehicle streams the list,
    and once it has been silent for `timeout_s` the indices that were lost are read by
    index, as QGroundControl and MAVProxy do, `READ_WINDOW` at a time. The budget is the
    mission protocol's: each index is asked up to `(retries + 1) * attempts` times (an
    item's requests over a transfer's attempts), the whole list ends at
    `timing.list_budget_s(count)`, and `retries + 1` silent rounds in a row end it as a
    dead link. Raises `NoParamProtocol` when nothing answers, `TransferTimeout` when some
    values never arrive.
    """
    by_index: dict[int, ParamValue] = {}
    count: int | None = None
    requests = 0
    while count is None:
        if requests > timing.retries:
            raise NoParamProtocol(
                f"the vehicle did not answer PARAM_REQUEST_LIST ({timing.retries} retries, "
                f"{timing.timeout_s:g} s apart): it has no parameter protocol"
            )
        requests += 1
        link.send(ParamRequestList())
        count = _stream(link, by_index, timing, progress)
    deadline = link.clock.now() + timing.list_budget_s(count)
    per_index = (timing.retries + 1) * timing.attempts
    sent: dict[int, int] = {}
    silent = 0  # rounds in a row in which nothing came
    while True:
        missing = [i for i in range(count) if i not in by_index]
        if not missing:
            break
        pending = [i for i in missing if sent.get(i, 0) < per_index]
        why = ""
        if not pending:
            why = f"{per_index} requests each"
        elif silent > timing.retries:
            why = f"silent for {silent} rounds of {timing.item_timeout_s:g} s"
        elif link.clock.now() >= deadline:
            why = f"the {timing.list_budget_s(count):g} s the list may take ran out"
        if why:
            raise TransferTimeout(
                f"{len(missing)} of the vehicle's {count} parameters never arrived (indices "
                f"{', '.join(map(str, missing[:5]))}{', ...' if len(missing) > 5 else ''}; "
                f"{why})"
            )
        batch = pending[:READ_WINDOW]
        log.debug("re-reading parameters %s by index", batch)
        for index in batch:
            sent[index] = sent.get(index, 0) + 1
            link.send(ParamRequestRead(name="", index=index))
        silent += 1
        round_end = link.clock.now() + timing.item_timeout_s
        while any(i not in by_index for i in batch):
            value = link.receive_param(round_end)
            if value is None:
                break
            silent = 0
            count = _keep(value, by_index, count)
            if progress is not None:
                progress(len(by_index), count)
    return by_index


def _stream(
    link: ParamLink,
    by_index: dict[int, ParamValue],
    timing: Timing,
    progress: Progress | None,
) -> int | None:
    """Receive a streamed list until `timeout_s` of silence; the vehicle's count (None if
    nothing came)."""
    count: int | None = None
    deadline = link.clock.now() + timing.timeout_s
    while True:
        value = link.receive_param(deadline)
        if value is None:
            return count
        count = _keep(value, by_index, count)
        if progress is not None:
            progress(len(by_index), count)
        if len(by_index) >= count:
            return count
        deadline = link.clock.now() + timing.timeout_s


def _keep(value: ParamValue, by_index: dict[int, ParamValue], count: int | None) -> int:
    """Keep a listed value; the count as the vehicle last said it."""
    if 0 <= value.index < value.count:
        by_index[value.index] = value
    else:  # an echo of someone's set (index -1): newer than the listed value
        for index, listed in by_index.items():
            if listed.name == value.name:
                by_index[index] = ParamValue(
                    name=value.name,
                    value=value.value,
                    param_type=value.param_type,
                    count=value.count,
                    index=index,
                )
    if value.count != count:
        for index in [i for i in by_index if i >= value.count]:
            del by_index[index]
    return value.count


FLOAT32_MIN_NORMAL = 1.1754943508222875e-38  # below it a float32 loses precision, then is 0


def _as_stored(value: float, param_type: int) -> float:
    """`value` as a vehicle of `param_type` holds it: its float32 for REAL32, the integer
    for the integer types. ValueError (bad input) when the type cannot hold it: beyond
    float32 (3.4e38), so small that float32 keeps it as 0 or a subnormal (1e-50 would be
    stored as 0), not whole or out of range for an integer type."""
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number, found {value!r}")
    param_to_wire(value, param_type, c_cast=False)  # raises for what the type cannot hold
    if is_integer_param(param_type):
        return float(value)
    stored = _float32(value)
    if value != 0 and abs(stored) < FLOAT32_MIN_NORMAL:
        kept = "0" if stored == 0 else f"the subnormal {stored:.9g}"
        raise ValueError(
            f"{value!r} is below what a float32 holds ({FLOAT32_MIN_NORMAL:.9g} at the "
            f"least, or 0): the vehicle would store {kept}"
        )
    return stored


def set_param(
    link: ParamLink,
    name: str,
    value: float,
    timing: Timing,
    *,
    current: ParamValue | None = None,
) -> float:
    """Set `name` to `value` and return what the vehicle stored, from its PARAM_VALUE echo.

    The parameter is read first, for its type (vehicles refuse a PARAM_SET of another
    type), unless `current` is its PARAM_VALUE already read. An echo with another value
    is confirmed by sending the set once more (a late answer to the read would look the
    same), then raises `ParamRejected`; no echo within the retries raises
    `TransferTimeout`, no such parameter `ParamNotFound`, a vehicle without the protocol
    `NoParamProtocol`, and a value the type cannot hold `InputError` (bad input) before
    anything is written.
    """
    if current is None or current.name != name:
        current = read_values(link, [name], timing).get(name)
    if current is None:
        raise ParamNotFound(name)
    try:
        wanted = _as_stored(value, current.param_type)
    except ValueError as exc:
        raise InputError(f"{name} ({param_type_name(current.param_type)}): {exc}") from None
    log.info("setting %s to %s (was %s)", name, param_number(wanted), param_number(current.value))
    request = ParamSet(name=name, value=wanted, param_type=current.param_type)
    # A set is idempotent, so a lost echo is sent again within the mission protocol's
    # budget for one item: its retries over every attempt of a transfer.
    resends = (timing.retries + 1) * timing.attempts - 1
    silent = 0
    disagreed: float | None = None
    link.send(request)
    deadline = link.clock.now() + timing.timeout_s
    sent, heard = 1, 0  # heard: PARAM_VALUEs of any parameter (a lossy link, not a dead one)
    while True:
        echo = link.receive_param(deadline)
        if echo is not None:
            heard += 1
        if echo is None:
            silent += 1
            if silent > resends:
                # Said as a transfer's give-up says it (link.transfer): why, then the counts.
                # The vehicle answered for this parameter (its value is `current`), so its
                # silence now is the link's, however few of the echoes came.
                raise TransferTimeout(
                    "the link lost messages: the vehicle did not confirm "
                    f"{name} = {param_number(wanted)} (no PARAM_VALUE of it after {sent} "
                    f"PARAM_SETs, {timing.timeout_s:g} s apart; {sent} messages sent, "
                    f"{heard} received)"
                )
            log.debug("no echo for %s: PARAM_SET again (retry %d)", name, silent)
        elif echo.name != name:
            continue
        elif _agrees(echo.value, wanted, echo.param_type):
            return echo.value
        elif disagreed is None:
            disagreed = echo.value
            log.debug("%s echoed %s, not %s: PARAM_SET again", name, echo.value, wanted)
        else:
            raise ParamRejected(name, wanted, echo.value, asked=value)
        link.send(request)
        sent += 1
        deadline = link.clock.now() + timing.timeout_s


def _agrees(stored: float, wanted: float, param_type: int) -> bool:
    """Whether the echo holds what was sent: the float32 of the request for REAL32 (an
    echo is a float32 already), the very integer for the integer types."""
    if param_type == ParamType.REAL32:
        return _float32(stored) == wanted
    return stored == wanted


def _float32(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def set_params(
    link: ParamLink, values: Mapping[str, float], timing: Timing, *, skip_held: bool = True
) -> tuple[Applied, ...]:
    """Set each of `values` (a parameter file's, say), each echo verified; what was
    written, in order. All are read first: a name the vehicle lacks (`ParamNotFound`) or a
    value its type cannot hold (`InputError`) stops everything before anything is written.
    With `skip_held`, values the vehicle already holds (as it stores them) are not sent."""
    current = read_values(link, values, timing)
    absent = [name for name in values if name not in current]
    if absent:
        raise ParamNotFound(", ".join(absent), detail="; nothing was set")
    wanted: dict[str, float] = {}
    for name, value in values.items():
        param_type = current[name].param_type
        try:
            wanted[name] = _as_stored(value, param_type)
        except ValueError as exc:
            raise InputError(
                f"{name} ({param_type_name(param_type)}): {exc}; nothing was set"
            ) from None
    applied: list[Applied] = []
    for name, value in wanted.items():
        was = current[name].value
        if skip_held and was == value:
            continue
        now = set_param(link, name, value, timing, current=current[name])
        applied.append(Applied(name=name, was=was, now=now))
    return tuple(applied)


# ---------------------------------------------------------------------------------------
# The upload's check


@dataclass(frozen=True, kw_only=True)
class Applied:
    """One parameter `--apply-params` wrote: its name, its value before and after."""

    name: str
    was: float
    now: float


@dataclass(frozen=True, kw_only=True)
class ParamCheck:
    """What the upload's parameter check found and did."""

    findings: tuple[ParamFinding, ...] = ()
    applied: tuple[Applied, ...] = ()
    ignored: tuple[ParamFinding, ...] = ()
    supported: bool = True  # False: the vehicle has no parameter protocol; nothing checked

    @property
    def warnings(self) -> tuple[str, ...]:
        """What a user should hear even when the upload succeeds."""
        if not self.supported:
            return (
                "the vehicle answered no parameter request: its parameters were not "
                "checked against the mission's",
            )
        return tuple(f"ignored: {f.message()}" for f in self.ignored)

    def summary(self) -> str:
        if not self.supported:
            return "parameters not checked (no parameter protocol)"
        parts = [f"{len(self.findings)} parameters checked"]
        if self.applied:
            parts.append(f"{len(self.applied)} set")
        if self.ignored:
            parts.append(f"{len(self.ignored)} ignored")
        return ", ".join(parts)


def needs_for(
    params: str | os.PathLike[str] | Sequence[ParamNeed], firmware: Firmware
) -> tuple[ParamNeed, ...]:
    """Needs as given, or read from a parameter file (mission.param) for `firmware`."""
    if isinstance(params, (str, os.PathLike)):
        return needs_from_param_file(params, firmware)
    return tuple(params)


def check_params(
    link: ParamLink,
    needs: Sequence[ParamNeed],
    timing: Timing,
    *,
    apply: bool = False,
    ignore: bool = False,
) -> ParamCheck:
    """Read every name of every need from the vehicle and check each need.

    Names are read by name, all of them at once (`_read_by_name`): a mission states about
    ten, and the alternatives a firmware has for one need cost nothing more when the
    vehicle has the first. The full list is never faster: ArduPlane has over a thousand
    parameters and streams them at most five per loop at 30 % of the link, about half a
    minute on a 57600-baud radio, against a round trip or two here. So the list is read
    only for a need none of whose names answered (`_settle`: lacking or lost?), after
    `(retries + 1) * item_timeout_s`; a list that cannot be read raises `ParamUnanswered`
    (a link failure) rather than calling the need's parameter missing.

    A need that is not met raises `ParamCheckFailed` naming each parameter, the vehicle's
    value and the need, unless `apply` (set each to the finding's `set_to` under the
    vehicle's own name, each echo verified, in its persistent storage) or `ignore` (kept in
    the report's `ignored`). A vehicle without the parameter protocol gives a report with
    `supported` False.
    """
    if apply and ignore:
        raise InputError("expected one of --apply-params and --ignore-params, found both")
    if not needs:
        return ParamCheck()
    names = list(dict.fromkeys(_check_name(name) for need in needs for name in need.names))
    try:
        values, sent = _read_by_name(link, names, timing)
    except NoParamProtocol as exc:
        log.info("parameters not checked: %s", exc)
        return ParamCheck(supported=False)
    # A need none of whose names answered is settled by the list: it may be loss. A need
    # with one name answered is decided: its names are one parameter's names across
    # firmware versions (renames), and a firmware has one of them.
    undecided = [
        name for need in needs if not any(n in values for n in need.names) for name in need.names
    ]
    if undecided:
        _settle(link, list(dict.fromkeys(undecided)), values, sent, timing)
    vehicle = {name: v.value for name, v in values.items()}
    findings = check_vehicle_params(needs, vehicle)
    failing = [f for f in findings if not f.ok]
    for finding in findings:
        log.info("parameter check: %s", finding.message())
    if not failing:
        return ParamCheck(findings=findings)
    if ignore:
        for finding in failing:
            log.info("ignored: %s", finding.message())
        return ParamCheck(findings=findings, ignored=tuple(failing))
    if not apply:
        raise ParamCheckFailed(
            _refusal(
                failing,
                "nothing was uploaded: --apply-params sets them on the vehicle (persistently), "
                "--ignore-params uploads anyway",
            ),
            findings,
        )
    unsettable = [f for f in failing if f.name is None or f.set_to is None]
    if unsettable:
        raise ParamCheckFailed(
            _refusal(unsettable, "nothing was set or uploaded: the vehicle has none of the names"),
            findings,
        )
    return ParamCheck(
        findings=findings, applied=_apply(link, failing, needs, values, vehicle, timing)
    )


def _apply(
    link: ParamLink,
    failing: Sequence[ParamFinding],
    needs: Sequence[ParamNeed],
    values: Mapping[str, ParamValue],
    vehicle: dict[str, float],
    timing: Timing,
) -> tuple[Applied, ...]:
    # Every value is checked against its parameter's type before any is written: a need
    # of 300 for an INT8 is refused with the vehicle untouched, not after the first sets.
    for finding in failing:
        assert finding.name is not None and finding.set_to is not None
        param_type = values[finding.name].param_type
        try:
            _as_stored(finding.set_to, param_type)
        except ValueError as exc:
            raise ParamCheckFailed(
                f"cannot set {finding.name} ({param_type_name(param_type)}) to what the "
                f"mission needs: {exc}; nothing was set or uploaded",
                failing,
            ) from None
    applied: list[Applied] = []
    for finding in failing:
        assert finding.name is not None and finding.set_to is not None
        was = vehicle[finding.name]
        try:
            now = set_param(
                link, finding.name, finding.set_to, timing, current=values[finding.name]
            )
        except UavplanError as exc:
            done = "; ".join(
                f"{a.name} {param_number(a.was)} -> {param_number(a.now)}" for a in applied
            )
            kept = f" (already written: {done})" if applied else ""
            raise ParamCheckFailed(f"{exc}; nothing was uploaded{kept}", failing) from exc
        vehicle[finding.name] = now
        applied.append(Applied(name=finding.name, was=was, now=now))
    still = [f for f in check_vehicle_params(needs, vehicle) if not f.ok]
    if still:
        raise ParamCheckFailed(
            _refusal(still, "nothing was uploaded: they still fail after being set"), still
        )
    return tuple(applied)


def _refusal(failing: Sequence[ParamFinding], outcome: str) -> str:
    lines = "".join(f"\n  {f.message()}" for f in failing)
    what = "parameter does" if len(failing) == 1 else "parameters do"
    return f"{len(failing)} vehicle {what} not meet the mission's needs:{lines}\n{outcome}"
