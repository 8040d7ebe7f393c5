"""The link stage's doors: open a MAVLink session to a vehicle, wait for it, and upload,
download or clear its mission; what `uavplan upload`, `download` and `clear` run."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

from mission_planner.errors import UserError
from mission_planner.link.mavlink import DEFAULT_GCS_URL, MavlinkLink, signing_key
from mission_planner.link.transfer import (
    Progress,
    Timing,
    UploadReport,
    clear_all,
    download_mission,
    upload_mission,
)
from mission_planner.mission.model import Firmware, Mission

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class Session:
    """How to reach the vehicle: the URL (pymavlink's or MAVSDK's spelling), the per-message
    timeout and retries (as QGroundControl's), which vehicle, signing, and a `.tlog`."""

    url: str = DEFAULT_GCS_URL
    timeout_s: float = 1.5
    retries: int = 5
    attempts: int = 3
    target_system: int | None = None
    target_component: int | None = None
    signing_key: str | None = None  # 64 hex digits, or a passphrase (SHA-256, as MAVProxy)
    tlog: str | Path | None = None

    @property
    def timing(self) -> Timing:
        if self.attempts < 1:
            raise UserError(f"expected at least 1, found {self.attempts}", field="--attempts")
        return Timing.from_timeout(self.timeout_s, retries=self.retries, attempts=self.attempts)


def _session(url: str | None, session: Session | None) -> Session:
    """`url` (when given) over the session's own; the defaults without either."""
    base = session or Session()
    return replace(base, url=url) if url is not None else base


@contextmanager
def connected(session: Session) -> Iterator[MavlinkLink]:
    """An open link whose peer has sent its heartbeat (bounded by the session's timing)."""
    timing = session.timing
    key = signing_key(session.signing_key) if session.signing_key is not None else None
    with MavlinkLink(session.url, signing_key=key, tlog=session.tlog) as link:
        log.info("waiting for a vehicle's heartbeat on %s", session.url)
        link.wait_heartbeat(
            timing.heartbeat_wait_s,
            system_id=session.target_system,
            component_id=session.target_component,
        )
        yield link


@dataclass(frozen=True, kw_only=True)
class Upload:
    """What an upload did: the transfer's report, and the numbering it was sent in."""

    report: UploadReport
    firmware: Firmware
    renumbered: bool  # the mission was renumbered for the vehicle's firmware

    def summary(self) -> str:
        again = f" (renumbered for {self.firmware.value})" if self.renumbered else ""
        return f"{self.report.summary()}{again}"


def upload(
    mission: Mission,
    url: str | None = None,
    *,
    firmware: Firmware | str | None = None,
    verify: bool = True,
    session: Session | None = None,
    progress: Progress | None = None,
) -> Upload:
    """Upload `mission` (and its geofence, where the vehicle takes one) and, with `verify`,
    read both back and compare. `firmware` says which numbering the vehicle expects
    (default: what its heartbeat says, else the mission's); the mission is renumbered for
    it (home added or dropped), since sending one firmware's numbering to the other eats
    or invents an item. Raises a `TransferError` when the vehicle refuses or stops
    answering: a return is an upload the vehicle acknowledged."""
    session = _session(url, session)
    wanted = Firmware(firmware) if firmware is not None else None
    with connected(session) as link:
        hint = link.peer.firmware_hint if link.peer is not None else None
        if wanted is not None and hint is not None and wanted.value != hint:
            raise UserError(
                f"expected the vehicle's firmware, found {wanted.value} but the vehicle "
                f"reports {hint}",
                field="--firmware",
            )
        target = wanted or (Firmware(hint) if hint else mission.firmware)
        renumbered = target is not mission.firmware
        log.info("uploading %d items (%s numbering)", len(mission.items), target.value)
        report = upload_mission(
            link,
            mission.with_firmware(target),
            timing=session.timing,
            verify=verify,
            progress=progress,
        )
    return Upload(report=report, firmware=target, renumbered=renumbered)


def download(
    url: str | None = None,
    *,
    firmware: Firmware | str | None = None,
    session: Session | None = None,
    progress: Progress | None = None,
) -> Mission:
    """The vehicle's mission (and geofence circles, where it keeps them). `firmware`
    says how to number it (default: the vehicle's heartbeat, else ArduPilot)."""
    session = _session(url, session)
    with connected(session) as link:
        hint = link.peer.firmware_hint if link.peer is not None else None
        chosen = Firmware(firmware or hint or Firmware.ARDUPILOT.value)
        return download_mission(link, firmware=chosen, timing=session.timing, progress=progress)


def clear(url: str | None = None, *, session: Session | None = None) -> tuple[str, ...]:
    """Clear the vehicle's mission (acknowledged, or a TransferError), then its geofence and
    rally points where it keeps them; the lists it acknowledged clearing."""
    session = _session(url, session)
    with connected(session) as link:
        return clear_all(link, timing=session.timing)
