"""The link stage's doors: open a MAVLink session to a vehicle, wait for it, and upload,
download or clear its mission; what `uavplan upload`, `download` and `clear` run."""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from mission_planner.errors import InputError
from mission_planner.firmware import Firmware, profile_for_autopilot, profile_of
from mission_planner.firmware.ardupilot import AP_FENCE_SD_MAX_BYTES
from mission_planner.limits import (
    MAX_LINK_ATTEMPTS,
    MAX_LINK_RETRIES,
    MAX_LINK_TIMEOUT_S,
    MAX_LINK_WAIT_S,
    MIN_LINK_TIMEOUT_S,
)
from mission_planner.link.errors import (
    MissionRefused,
    NoParamProtocol,
    TransferError,
    TransferTimeout,
    VehicleNotReady,
)
from mission_planner.link.mavlink import (
    DEFAULT_GCS_URL,
    GCS_SYSTEM_ID,
    HEARTBEAT_PERIOD_S,
    STARTING_STATES,
    MavlinkLink,
    Peer,
    mav_state_name,
    process_component_id,
    signing_key,
)
from mission_planner.link.transfer import (
    ArduPilotRules,
    Progress,
    Timing,
    UploadReport,
    VerifyRules,
    ardupilot_fence_bytes,
    check_fence,
    check_sendable,
    clear_all,
    download_mission,
    mission_fence_items,
    upload_mission,
    verify_rules,
)
from mission_planner.mission.model import Mission

if TYPE_CHECKING:
    import os

    from mission_planner.link.params import ParamCheck
    from mission_planner.mission.params import ParamNeed

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class Session:
    """How to reach the vehicle: the URL (pymavlink's or MAVSDK's spelling), the per-message
    timeout and retries (as QGroundControl's), which vehicle, signing, and a `.tlog`.

    `source_system`/`source_component`: who we are on the link. System 255 is the ground
    stations' (ArduPilot's MAV_GCS_SYSID default, which only its GCS failsafe and RC
    overrides look at: it takes mission uploads from any system and component). The
    component defaults to one of this process's own (`process_component_id`), so that two
    uavplan processes are two ground stations to a vehicle, whose uploads cannot mix."""

    url: str = DEFAULT_GCS_URL
    timeout_s: float = 1.5
    retries: int = 5
    attempts: int = 3
    target_system: int | None = None
    target_component: int | None = None
    signing_key: str | None = None  # 64 hex digits, or a passphrase (SHA-256, as MAVProxy)
    tlog: str | Path | None = None
    wait_s: float = 30.0  # for a vehicle whose heartbeat says it is starting up (--wait)
    source_system: int = GCS_SYSTEM_ID
    source_component: int | None = None  # None: this process's own

    @property
    def component_id(self) -> int:
        return self.source_component or process_component_id()

    @property
    def timing(self) -> Timing:
        """The transfer's timing; InputError (bad input, naming the option) for a setting
        outside its range (docs/limits.md), the same ranges the command line takes."""
        _within(self.timeout_s, MIN_LINK_TIMEOUT_S, MAX_LINK_TIMEOUT_S, "--timeout", "seconds")
        _within(self.retries, 0, MAX_LINK_RETRIES, "--retries", "resends")
        _within(self.attempts, 1, MAX_LINK_ATTEMPTS, "--attempts", "attempts")
        _within(self.wait_s, 0, MAX_LINK_WAIT_S, "--wait", "seconds")
        return Timing.from_timeout(
            self.timeout_s, retries=self.retries, attempts=self.attempts, ready_wait_s=self.wait_s
        )


def _within(value: float, low: float, high: float, option: str, what: str) -> None:
    if isinstance(value, bool) or not low <= value <= high:  # NaN fails too
        raise InputError(f"expected {what} from {low:g} to {high:g}, found {value!r}", field=option)


def _session(url: str | None, session: Session | None) -> Session:
    """`url` (when given) over the session's own; the defaults without either."""
    base = session or Session()
    return replace(base, url=url) if url is not None else base


# A NO_SPACE or DENIED this soon after the heartbeat first said the vehicle is up still
# belongs to its start: the state can change a beat before the mission storage is there.
STARTUP_GRACE_S = 2 * HEARTBEAT_PERIOD_S
# While its heartbeat still says it is starting, a refused upload is tried again this often.
RETRY_S = 2 * HEARTBEAT_PERIOD_S


class VehicleReadiness:
    """Whether the vehicle is up, from its heartbeat's system_status (`Peer`), and the wait
    for it: one budget of `timing.ready_wait_s` from the moment it is first seen starting
    (BOOT, CALIBRATING, POWEROFF), for the wait before the first mission message and for
    the refusals (NO_SPACE, DENIED) it answers while it starts."""

    def __init__(self, timing: Timing) -> None:
        self.timing = timing
        self._link: MavlinkLink | None = None
        self._since: float | None = None  # when it was first seen starting
        self._state: str | None = None  # the starting state last seen, for messages
        self._refusals: list[MissionRefused] = []

    def bind(self, link: MavlinkLink) -> None:
        self._link = link

    def _peer(self) -> Peer | None:
        return self._link.peer if self._link is not None else None

    def starting(self) -> str | None:
        """The state the vehicle is starting up in ('BOOT'), or left less than
        `STARTUP_GRACE_S` ago; None once it is up."""
        peer = self._peer()
        if peer is None:
            return None
        if peer.starting:
            return peer.status_name
        assert self._link is not None
        recent = self._link.clock.now() - peer.status_since < STARTUP_GRACE_S
        if peer.previous_status in STARTING_STATES and recent:
            return mav_state_name(peer.previous_status)
        return None

    def wait_until_ready(self, refused: MissionRefused | None = None) -> None:
        """Return once the heartbeat says the vehicle is up. After a refusal, no sooner
        than a heartbeat later, and at the latest `RETRY_S` later even if it still says it
        is starting (its answer may change before its state does). `VehicleNotReady` when
        the budget runs out."""
        link = self._link
        assert link is not None, "bind() the link first"
        now = link.clock.now()
        state = self.starting()
        if refused is None and state is None:
            return
        self._state = state or self._state
        if refused is not None:
            self._refusals.append(refused)
        if self._since is None:
            self._since = now
            log.info(
                "the vehicle is starting up (its heartbeat says %s): waiting up to %g s for it",
                self._state,
                self.timing.ready_wait_s,
            )
        deadline = self._since + self.timing.ready_wait_s
        earliest = now + HEARTBEAT_PERIOD_S if refused is not None else now
        retry = now + RETRY_S if refused is not None else math.inf
        while now < earliest or (self._starting_now() and now < retry):
            if now >= deadline:
                raise self._not_ready()
            link.receive(min(deadline, now + 0.1))  # heartbeats update link.peer meanwhile
            now = link.clock.now()
        if link.peer is not None and not link.peer.starting:
            log.info(
                "the vehicle is up (its heartbeat says %s) after %.1f s",
                link.peer.status_name,
                now - self._since,
            )

    def _starting_now(self) -> bool:
        peer = self._peer()
        if peer is None or not peer.starting:
            return False
        self._state = peer.status_name
        return True

    def _not_ready(self) -> VehicleNotReady:
        wait = self.timing.ready_wait_s
        if not self._refusals:
            return VehicleNotReady(
                f"the vehicle stayed in {self._state} for {wait:g} s (its heartbeat's "
                "system_status): it is still starting up; give it longer with --wait"
            )
        last = self._refusals[-1]
        times = "once" if len(self._refusals) == 1 else f"{len(self._refusals)} times"
        return VehicleNotReady(
            f"the vehicle refused the upload with {last.result_name} {times} while its "
            f"heartbeat said {self._state}, and was still starting up after {wait:g} s; "
            "give it longer with --wait"
        )


@contextmanager
def connected(session: Session, readiness: VehicleReadiness | None = None) -> Iterator[MavlinkLink]:
    """An open link whose peer has sent its heartbeat (bounded by the session's timing)
    and says it is up: a vehicle still starting (BOOT, CALIBRATING) is waited for, up to
    `session.wait_s`, before anything else is sent. `readiness` carries that wait on into
    the transfer (refusals while the vehicle starts)."""
    timing = session.timing
    readiness = readiness or VehicleReadiness(timing)
    key = signing_key(session.signing_key) if session.signing_key is not None else None
    with MavlinkLink(
        session.url,
        system_id=session.source_system,
        component_id=session.component_id,
        signing_key=key,
        tlog=session.tlog,
    ) as link:
        log.info(
            "waiting for a vehicle's heartbeat on %s (we are system %d component %d)",
            session.url,
            link.system_id,
            link.component_id,
        )
        link.wait_heartbeat(
            timing.heartbeat_wait_s,
            system_id=session.target_system,
            component_id=session.target_component,
        )
        readiness.bind(link)
        if readiness.starting() is not None:
            readiness.wait_until_ready()
        try:
            yield link
        except TransferTimeout as exc:
            hint = link.signing_hint()
            if hint is None:
                raise
            raise TransferTimeout(f"{exc}; {hint}") from exc


def _rules(link: MavlinkLink, numbering: Firmware, wanted: Firmware | None) -> VerifyRules:
    """Verify by the firmware the heartbeat names; else by the one `--firmware` names;
    else by MAVLink's own rules."""
    peer = link.peer
    autopilot = peer.autopilot if peer is not None else None
    mav_type = peer.mav_type if peer is not None else None
    if profile_for_autopilot(autopilot) is None and wanted is not None:
        autopilot = profile_of(wanted).autopilot
        mav_type = None  # the heartbeat's type is not that firmware's
    rules = verify_rules(autopilot=autopilot, mav_type=mav_type, numbering=numbering)
    log.info("comparing read-backs by what %s keeps", rules.firmware)
    return rules


def _fence_room(
    link: MavlinkLink, rules: VerifyRules, mission: Mission, timing: Timing
) -> VerifyRules:
    """ArduPilot's rules with the fence storage of this vehicle: asked for (BRD_SD_FENCE,
    the kB of fence storage on its SD card) only when the fence needs more than the
    built-in area, since most fences fit and most vehicles keep it there."""
    if not isinstance(rules, ArduPilotRules):
        return rules
    if ardupilot_fence_bytes(mission_fence_items(mission)) <= rules.fence_storage_bytes:
        return rules
    from mission_planner.link.params import read_param

    try:
        sd_kb = read_param(link, "BRD_SD_FENCE", timing)
    except (NoParamProtocol, TransferError) as exc:
        log.info("BRD_SD_FENCE not read (%s): the fence storage is the built-in one", exc)
        return rules
    if sd_kb is None or not sd_kb > 0:
        return rules
    room = min(AP_FENCE_SD_MAX_BYTES, int(sd_kb) * 1024)
    log.info("BRD_SD_FENCE %g: %d bytes of fence storage on the SD card", sd_kb, room)
    return replace(rules, fence_storage_bytes=room)


@dataclass(frozen=True, kw_only=True)
class Upload:
    """What an upload did: the transfer's report, and the numbering it was sent in."""

    report: UploadReport
    firmware: Firmware
    renumbered: bool  # the mission was renumbered for the vehicle's firmware
    params: ParamCheck | None = None  # the parameter check before the upload, if asked

    def summary(self) -> str:
        again = f" (renumbered for {self.firmware.value})" if self.renumbered else ""
        checked = f"; {self.params.summary()}" if self.params is not None else ""
        return f"{self.report.summary()}{again}{checked}"


def upload(
    mission: Mission,
    url: str | None = None,
    *,
    firmware: Firmware | str | None = None,
    verify: bool = True,
    session: Session | None = None,
    progress: Progress | None = None,
    params: str | os.PathLike[str] | Sequence[ParamNeed] | None = None,
    apply_params: bool = False,
    ignore_params: bool = False,
) -> Upload:
    """Upload `mission` (and its geofence, where the vehicle takes one) and, with `verify`,
    read both back and compare. `firmware` says which numbering the vehicle expects
    (default: what its heartbeat says, else the mission's); the mission is renumbered for
    it (home added or dropped), since sending one firmware's numbering to the other eats
    or invents an item. Raises a `TransferError` when the vehicle refuses or stops
    answering: a return is an upload the vehicle acknowledged.

    A vehicle whose heartbeat says it is starting up is waited for (`session.wait_s`), and
    the read-back is compared by what its firmware keeps (`transfer.VerifyRules`: the
    heartbeat's autopilot, else `firmware`'s, else MAVLink's own).

    `params` (the needs, or a mission.param file read for the target firmware) are checked
    against the vehicle before any mission message goes out (`link.params.check_params`):
    a need not met raises `ParamCheckFailed`, unless `apply_params` sets it on the vehicle
    (persistently) or `ignore_params` uploads anyway."""
    session = _session(url, session)
    wanted = Firmware(firmware) if firmware is not None else None
    # Bad items are bad input: refused before the vehicle is even looked for.
    check_sendable(mission.items)
    check_fence(mission)
    readiness = VehicleReadiness(session.timing)
    with connected(session, readiness) as link:
        hint = link.peer.firmware_hint if link.peer is not None else None
        if wanted is not None and hint is not None and wanted.value != hint:
            raise InputError(
                f"expected the vehicle's firmware, found {wanted.value} but the vehicle "
                f"reports {hint}",
                field="--firmware",
            )
        target = wanted or (Firmware(hint) if hint else mission.firmware)
        renumbered = target is not mission.firmware
        checked = None
        if params is not None:
            from mission_planner.link.params import check_params, needs_for

            checked = check_params(
                link,
                needs_for(params, target),
                session.timing,
                apply=apply_params,
                ignore=ignore_params,
            )
        log.info("uploading %d items (%s numbering)", len(mission.items), target.value)
        rules = _fence_room(link, _rules(link, target, wanted), mission, session.timing)
        report = upload_mission(
            link,
            mission.with_firmware(target),
            timing=session.timing,
            verify=verify,
            progress=progress,
            rules=rules,
            readiness=readiness,
        )
    return Upload(report=report, firmware=target, renumbered=renumbered, params=checked)


def download(
    url: str | None = None,
    *,
    firmware: Firmware | str | None = None,
    session: Session | None = None,
    progress: Progress | None = None,
) -> Mission:
    """The vehicle's mission (and geofence polygons and circles, where it keeps them). `firmware`
    says how to number it (default: the vehicle's heartbeat, else ArduPilot). What an
    ArduPilot holds is written as it holds it: altitudes in whole centimetres."""
    session = _session(url, session)
    with connected(session) as link:
        hint = link.peer.firmware_hint if link.peer is not None else None
        chosen = Firmware(firmware or hint or Firmware.ARDUPILOT.value)
        wanted = Firmware(firmware) if firmware is not None else None
        return download_mission(
            link,
            firmware=chosen,
            timing=session.timing,
            progress=progress,
            rules=_rules(link, chosen, wanted),
        )


def clear(url: str | None = None, *, session: Session | None = None) -> tuple[str, ...]:
    """Clear the vehicle's mission (acknowledged, or a TransferError), then its geofence and
    rally points where it keeps them; the lists it acknowledged clearing."""
    session = _session(url, session)
    with connected(session) as link:
        return clear_all(link, timing=session.timing)
