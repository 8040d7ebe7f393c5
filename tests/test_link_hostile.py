"""Issue 16, the link rows: hostile links and hostile neighbours against real peers on
127.0.0.1 (`uavplan sitl` as a child process, MAVSDK's MissionRawServer, our pymavlink
vehicle, a seeded lossy relay). Two uploads at once, lossy links, strangers on the link,
signing mismatches, refusals naming the item, bad link options, unsendable numbers.

The full lossy-link measurement (50 uploads at 20 %, 10 at 35 %) runs with
UAVPLAN_LOSSY_FULL=1; the default suite runs a smaller count of the same test. So does
the one of uploads with their parameter check against the SITL vehicle."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as dialect
from test_transfer import FAST_FLAGS, MAVSDK_TIMEOUT_S, paper_mission

from mission_planner.cli import exit_code
from mission_planner.errors import UavplanError
from mission_planner.firmware import Firmware
from mission_planner.link.errors import MissionRefused, ParamCheckFailed, ParamError
from mission_planner.link.mavlink import (
    MavlinkLink,
    MissionAck,
    MissionItemMessage,
    MissionMessage,
    MissionRequest,
    MissionRequestList,
    MissionResult,
    MissionType,
    over_the_wire,
    process_component_id,
)
from mission_planner.link.params import (
    check_params,
    needs_for,
    set_params,
)
from mission_planner.link.session import Session, connected, upload
from mission_planner.link.transfer import (
    Timing,
    download_mission,
    upload_mission,
    verify_rules,
)
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import read_mission, write_mission
from mission_planner.mission.model import MavAutopilot, MavType, Mission
from mission_planner.mission.params import write_mission_params
from mission_planner.world.scenario_file import load_scenario

from handmade import paper_zigzag_m
from helpers import MISSIONS, ROOT, run_cli, run_cli_forked
from peers import (
    LOCALHOST,
    LossyRelay,
    MavsdkAutopilot,
    MissionServer,
    PymavlinkVehicle,
    RecordingLink,
    SitlProcess,
    free_udp_port,
)

PAPER = MISSIONS / "paper.yaml"
FULL = os.environ.get("UAVPLAN_LOSSY_FULL") == "1"


def run(*argv: str, timeout_s: float = 90) -> subprocess.CompletedProcess[str]:
    return run_cli(*argv, timeout_s=timeout_s, env={**os.environ, "PYTHONPATH": str(ROOT)})


def _sitl_rules() -> object:
    return verify_rules(
        autopilot=MavAutopilot.ARDUPILOTMEGA, mav_type=MavType.FIXED_WING,
        numbering=Firmware.ARDUPILOT,
    )  # fmt: skip


def holds(downloaded: Mission, sent: Mission) -> bool:
    """Whether the vehicle's list is `sent`, whole, by what ArduPlane keeps of each item."""
    rules = _sitl_rules()
    items = [rules.to_send(i, MissionType.MISSION) for i in sent.items]  # type: ignore[attr-defined]
    return not rules.differences(items, downloaded.items, mission_type=MissionType.MISSION)  # type: ignore[attr-defined]


@pytest.fixture
def listening_sitl() -> Iterator[tuple[SitlProcess, int]]:
    """`uavplan sitl` listening on a free port, where several ground stations can send."""
    port = free_udp_port()
    vehicle = SitlProcess(PAPER, f"udpin:{LOCALHOST}:{port}", "--boot-s", "0", speedup=50.0)
    try:
        yield vehicle, port
    finally:
        if vehicle.proc.poll() is None:
            vehicle.proc.send_signal(signal.SIGCONT)
        vehicle.stop()


# ---------------------------------------------------------------------------------------
# Two uploads at once.


def _longer(mission: Mission, extra: int) -> Mission:
    """`mission` with `extra` more waypoints before its last item (RTL)."""
    items = list(mission.items)
    last = items.pop()
    for k in range(extra):
        base = items[-1]
        items.append(replace(base, seq=len(items), latitude_deg=base.latitude_deg + 1e-4 * (k + 1)))
    items.append(replace(last, seq=len(items)))
    return replace(mission, items=tuple(items))


def _other_altitudes(mission: Mission) -> Mission:
    """As many items, but the first three waypoints 17 m higher: a mix of the two differs
    from both only in the items it took from the first."""
    items = [
        replace(i, altitude_m=i.altitude_m + 17.0) if 3 <= i.seq <= 5 else i for i in mission.items
    ]
    return replace(mission, items=tuple(items))


class _Uploader:
    """`uavplan -v upload FILE` as a child process, its stderr read line by line."""

    def __init__(self, *argv: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mission_planner", "-v", "upload", *argv],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        self.err: list[str] = []
        self.waiting = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.err.append(line)
            if "waiting up to" in line and "heartbeat" in line:
                self.waiting.set()

    def finish(self) -> tuple[int, str, str]:
        assert self.proc.stdout is not None
        out = self.proc.stdout.read()
        code = self.proc.wait(timeout=90)
        self._reader.join(timeout=5)
        return code, out, "".join(self.err)


@pytest.mark.slow
@pytest.mark.parametrize("other", [_longer, _other_altitudes], ids=["more-items", "same-count"])
def test_two_concurrent_uploads_leave_one_mission_whole_and_one_success(
    listening_sitl: tuple[SitlProcess, int], tmp_path: Path, other: object
) -> None:
    vehicle, port = listening_sitl
    # 170 items, so that each upload and read-back takes longer than two processes take
    # to react to one heartbeat.
    base = _longer(replace(paper_mission(), fence_circles=()), 150)
    missions = [base, other(base, 7) if other is _longer else other(base)]  # type: ignore[operator]
    assert missions[0].items != missions[1].items
    files = [write_mission(m, tmp_path / f"m{k}.plan") for k, m in enumerate(missions)]
    url = f"udpout:{LOCALHOST}:{port}"
    for _ in range(3):  # a busy machine may start one so late that the two never overlap
        # Hold the vehicle still until both wait for its heartbeat, so that both see its
        # next one at once and send MISSION_COUNT within milliseconds of each other.
        vehicle.proc.send_signal(signal.SIGSTOP)
        uploaders = [_Uploader(str(f), "--connect", url, "--ignore-params") for f in files]
        assert process_component_id(uploaders[0].proc.pid) != process_component_id(
            uploaders[1].proc.pid
        )
        for uploader in uploaders:
            assert uploader.waiting.wait(timeout=30), "".join(uploader.err)
        vehicle.proc.send_signal(signal.SIGCONT)
        outcomes = [u.finish() for u in uploaders]
        codes = [code for code, _, _ in outcomes]
        if codes != [0, 0]:  # both done and verified: one after the other, not together
            break
    assert sorted(codes) == [0, 1], outcomes
    winner, loser = (0, 1) if codes[0] == 0 else (1, 0)
    assert "verified" in outcomes[winner][1]
    _, out, err = outcomes[loser]
    assert out == ""  # nothing on stdout without a confirmed transfer
    assert "MAV_MISSION_DENIED" in err and "another ground station" in err, err
    back = tmp_path / "back.plan"
    down = run("download", "--connect", url, "--out", str(back))
    assert down.returncode == 0, down.stderr
    held = read_mission(back)
    assert [holds(held, m) for m in missions] == [k == winner for k in range(2)]


# ---------------------------------------------------------------------------------------
# Lossy links.


@pytest.mark.slow
@pytest.mark.parametrize(
    ("drop", "uploads", "at_least"),
    [(0.2, 50 if FULL else 8, 50 if FULL else 8), (0.35, 10 if FULL else 4, 9 if FULL else 3)],
    ids=["20%", "35%"],
)
def test_uploads_and_downloads_outlast_a_lossy_link(
    drop: float, uploads: int, at_least: int
) -> None:
    """The paper mission and its geofence, through `drop` loss each way with duplicates and
    reordering, at the default retry settings (the budget grows with the list)."""
    mission = paper_mission()
    # Short timeouts keep the test quick; not so short that a busy machine's scheduling
    # (tens of milliseconds) reads as loss.
    lossy = Timing(timeout_s=0.15, item_timeout_s=0.05, retries=5, attempts=3)
    done = 0
    with (
        MavsdkAutopilot(timeout_s=0.05) as autopilot,
        LossyRelay(autopilot.port, seed=20240611 + int(drop * 100), drop=drop) as relay,
        MavlinkLink(relay.url) as link,
    ):
        link.wait_heartbeat(15.0)  # MAVSDK beats at 1 Hz, a fifth of them lost
        for _ in range(uploads):
            try:
                report = upload_mission(link, mission, timing=lossy)
            except MissionRefused:
                raise  # a refusal is not loss
            except UavplanError:
                continue
            assert report.verified and report.fence == "verified"
            done += 1
        # What the vehicle holds is the mission: never a success that is not true.
        result, kind, last = [u for u in autopilot.uploads if u[1] == 0][-1]
        assert (result, kind) == ("SUCCESS", 0)
        assert [over_the_wire(a) for a in mission.items] == list(last)
        got = download_mission(link, firmware=Firmware.ARDUPILOT, timing=lossy)
        assert [over_the_wire(a) for a in mission.items][1:] == list(got.items)[1:]
        assert len(got.fence_circles) == len(mission.fence_circles)
    print(f"{drop:.0%} loss: {done} of {uploads} uploads verified; relay {relay.up.stats}")
    assert done >= at_least


def _check_rounds(
    url: str, params: Path, firmware: Firmware, rounds: int, before: dict[str, float]
) -> list[str]:
    """`rounds` times: the vehicle's values put back to `before` (PARAM_SETs through the
    loss), then the upload's parameter check with --apply-params, in a session of its own
    as an upload opens. Each outcome: "ok", or the exception's class and message."""
    needs = needs_for(params, firmware)
    session = Session(url=url, timeout_s=LOSSY_TIMEOUT_S)
    outcomes = []
    for _ in range(rounds):
        try:
            with connected(session) as link:
                set_params(link, before, session.timing)
                checked = check_params(link, needs, session.timing, apply=True)
        except (ParamCheckFailed, ParamError) as exc:
            raise AssertionError(f"a refusal that is not true: {exc}") from exc
        except UavplanError as exc:
            assert exit_code(exc) == 1, exc  # a link failure, as upload exits with it
            outcomes.append(f"{type(exc).__name__}: {exc}")
            continue
        assert checked.supported and not [f for f in checked.findings if f.name is None]
        assert {a.name for a in checked.applied} == set(before)
        outcomes.append("ok")
    return outcomes


class _PatientSitl(SitlProcess):
    """`uavplan sitl` waited for up to 3 minutes: a loaded machine takes a while to import
    JSBSim, and how long is not what these tests measure."""

    def wait_for(self, text: str, timeout_s: float = 20) -> str:
        return super().wait_for(text, max(timeout_s, 180.0))


# For a 127.0.0.1 round trip through the relay and the SITL vehicle's loop (20 ms at most):
# a read waits a sixth of it, 50 ms. A late answer on a busy machine reads as one more
# loss, which the check outlasts as it does the relay's; longer waits only slow the test.
LOSSY_TIMEOUT_S = 0.3


@pytest.mark.slow
@pytest.mark.parametrize(("drop", "rounds"), [(0.2, 50), (0.35, 10)], ids=["20%", "35%"])
def test_the_parameter_check_outlasts_a_lossy_link_to_the_sitl_vehicle(
    tmp_path: Path, drop: float, rounds: int
) -> None:
    """The planner's paper mission and its mission.param against `uavplan sitl` through a
    lossy link (duplicates and reordering too): the upload's parameter check, with
    --apply-params, 50 times at 20 % loss each way and 10 times at 35 % (a vehicle of its
    own for each), each after the vehicle's values were put back so that it sets them
    again; then whole uploads.

    The vehicle has every parameter the mission names, so a refusal naming a parameter
    is a lie: a lost PARAM_VALUE once read as "the vehicle has none of ALT_SLOPE_MIN,
    GLIDE_SLOPE_MIN ..." (4 of 16 uploads at 35 %). At 20 % every check passes; at 35 % a
    check may fail, but only as a link failure (exit 1, saying what went unanswered)."""
    paper = load_scenario(PAPER)
    mission = build_mission_from(paper, paper_zigzag_m(paper))
    plan = write_mission(mission, tmp_path / "mission.plan")
    params = write_mission_params(mission, paper, tmp_path / "mission.param")
    needs = needs_for(params, Firmware.ARDUPILOT)
    assert len({name for need in needs for name in need.names}) >= 10  # renames included
    port = free_udp_port()
    vehicle = _PatientSitl(PAPER, f"udpin:{LOCALHOST}:{port}", "--boot-s", "0")
    try:
        direct = Session(url=f"udpout:{LOCALHOST}:{port}", timeout_s=LOSSY_TIMEOUT_S)
        with connected(direct) as link:  # what the vehicle holds before: some fail
            first = check_params(link, needs, direct.timing, ignore=True)
        before = {f.name: f.vehicle_value for f in first.ignored}
        assert before and None not in before
        with LossyRelay(port, seed=30 + int(drop * 100), drop=drop) as relay:
            results = _check_rounds(relay.url, params, Firmware.ARDUPILOT, rounds, before)  # type: ignore[arg-type]
            # And whole uploads, the check included, through the same loss.
            for _ in range(2 if FULL else 1):
                session = Session(url=relay.url, timeout_s=LOSSY_TIMEOUT_S)
                try:
                    done = upload(read_mission(plan), session=session, params=params)
                except (ParamCheckFailed, ParamError) as exc:
                    raise AssertionError(f"a refusal that is not true: {exc}") from exc
                except UavplanError as exc:
                    assert exit_code(exc) == 1 and drop > 0.3, exc
                    results.append(f"upload: {type(exc).__name__}: {exc}")
                    continue
                assert done.report.verified and done.params is not None
                results.append("ok")
        print(f"{drop:.0%} loss: {results.count('ok')} of {len(results)} "
              f"passed; relay {relay.up.stats}")  # fmt: skip
    finally:
        vehicle.stop()
    if drop < 0.3:
        assert results == ["ok"] * len(results), results
        return
    checks = [o for o in results if not o.startswith("upload: ")]
    failed = [o for o in checks if o != "ok"]
    assert len(failed) <= 2, failed  # the link's fault, and rare: each name is asked 6 times
    assert all("Timeout" in o or "Unanswered" in o for o in failed), failed
    # A whole upload at 35 % may also fail in the mission protocol, as lost messages
    # (exit 1), never as a parameter refusal: test_whole_uploads_at_35_percent_loss_...


def _with_rally(mission: Mission) -> Mission:
    """`mission` with two rally points near its home, 80 and 95 m above it."""
    home = mission.planned_home
    points = tuple(
        replace(home, latitude_deg=home.latitude_deg + d, altitude_m=alt)
        for d, alt in ((0.002, 80.0), (-0.002, 95.0))
    )
    return replace(mission, rally_points=points)


def _lost_not_refused(code: int | None, out: str, err: str) -> str:
    """The outcome of an upload: "ok" for exit 0, "lost" for exit 1 saying the link lost
    messages; anything else (a refusal, another exit, a hang, a traceback) fails the test."""
    if code == 0:
        assert "geofence verified" in out and "rally points verified" in out, out + err
        return "ok"
    assert code == 1, err
    assert "refused" not in err, err  # loss is not a refusal
    assert "the link lost messages: " in err, err
    assert "messages sent, " in err and " received)" in err, err
    return "lost"


@pytest.mark.slow
def test_whole_uploads_at_35_percent_loss_succeed_or_say_the_link_lost_messages(
    tmp_path: Path,
) -> None:
    """10 times `uavplan upload mission.plan --apply-params` (the planner's paper mission,
    its six threats as a geofence, its mission.param) to `uavplan sitl` through 35 % loss
    each way (duplicates, reordering): each exits 0, or 1 saying the link lost messages
    with the counts; never "vehicle refused". Before, the SITL vehicle's
    MAV_MISSION_OPERATION_CANCELLED during the geofence read-back (it gave up an upload
    whose last item was lost) read as "vehicle refused the geofence download"."""
    paper = load_scenario(PAPER)
    mission = _with_rally(build_mission_from(paper, paper_zigzag_m(paper)))
    assert mission.fence_circles  # the threats, uploaded as the geofence
    plan = write_mission(mission, tmp_path / "mission.plan")
    write_mission_params(mission, paper, tmp_path / "mission.param")
    port = free_udp_port()
    vehicle = _PatientSitl(PAPER, f"udpin:{LOCALHOST}:{port}", "--boot-s", "0")
    outcomes: list[str] = []
    try:
        with LossyRelay(port, seed=35, drop=0.35) as relay:
            for _ in range(10):
                # Forked from this process: the whole CLI, without a fresh interpreter's
                # seconds of imports each time (the relay's thread takes no lock).
                code, out, err = run_cli_forked(
                    "upload", str(plan), "--apply-params", "--connect", relay.url,
                    "--timeout", str(LOSSY_TIMEOUT_S), timeout_s=180,
                )  # fmt: skip
                outcomes.append(_lost_not_refused(code, out, err))
                if outcomes[-1] == "lost":
                    print(err.strip().splitlines()[-1])
            stats = relay.up.stats
    finally:
        vehicle.stop()
    print(f"35 % loss: {outcomes.count('ok')} of 10 uploads verified, "
          f"{outcomes.count('lost')} failed as lost messages; relay {stats}")  # fmt: skip
    assert len(outcomes) == 10


class _CancelsADownload(MissionServer):
    """Gives up a read of `mission_type` with MAV_MISSION_OPERATION_CANCELLED when item
    `seq` is asked for, `times` times (then serves it): a vehicle whose cancel of an
    upload it stopped hearing from lands in the read-back, and on demand."""

    def __init__(self, mission_type: int, seq: int, times: float = 1) -> None:
        super().__init__(timing=Timing(item_timeout_s=0.1))
        self.cancel_type, self.cancel_seq, self.times = mission_type, seq, times
        self.cancelled = 0
        self.reads = 0  # MISSION_REQUEST_LISTs of that list

    def _handle(self, message: MissionMessage, now: float) -> list[MissionMessage]:
        match message:
            case MissionRequestList(mission_type=mt) if mt == self.cancel_type:
                self.reads += 1
            case MissionRequest(seq=seq, mission_type=mt) if (
                mt == self.cancel_type and seq == self.cancel_seq and self.cancelled < self.times
            ):
                self.cancelled += 1
                return [MissionAck(result=MissionResult.OPERATION_CANCELLED, mission_type=mt)]
        return super()._handle(message, now)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("mission_type", "seq"),
    [
        (MissionType.MISSION, 0),
        (MissionType.MISSION, 7),
        (MissionType.FENCE, 2),
        (MissionType.RALLY, 1),
    ],
    ids=["mission-first-item", "mission-mid-list", "geofence", "rally"],
)
def test_a_read_back_the_vehicle_cancels_once_is_read_again(
    mission_type: int, seq: int, tmp_path: Path
) -> None:
    """Verify's read-back cancelled once (MAV_MISSION_OPERATION_CANCELLED) is read again
    and the upload succeeds; before, it was "vehicle refused the ... download"."""
    source = write_mission(_with_rally(paper_mission()), tmp_path / "paper.plan")
    server = _CancelsADownload(mission_type, seq)
    with PymavlinkVehicle(server=server) as vehicle:
        up = run("upload", str(source), "--connect", vehicle.url, *FAST_FLAGS, "--attempts", "1")
    assert up.returncode == 0, up.stderr
    assert "geofence verified" in up.stdout and "rally points verified: 2" in up.stdout, up.stdout
    assert server.cancelled == 1 and server.reads == 2  # cancelled, then read again


@pytest.mark.slow
def test_a_download_the_vehicle_cancels_once_is_started_again(tmp_path: Path) -> None:
    """`uavplan download` through a cancel mid-list: it starts the download again."""
    server = _CancelsADownload(MissionType.MISSION, 5)
    server.lists[MissionType.MISSION] = paper_mission().items
    out = tmp_path / "got.plan"
    with PymavlinkVehicle(server=server) as vehicle:
        down = run("download", "--out", str(out), "--connect", vehicle.url, *FAST_FLAGS)
    assert down.returncode == 0, down.stderr
    assert server.cancelled == 1 and server.reads == 2
    assert len(read_mission(out).items) == len(paper_mission().items)


@pytest.mark.slow
@pytest.mark.parametrize("command", ["upload", "download"])
def test_a_vehicle_that_cancels_every_read_fails_as_loss_not_refusal(
    command: str, tmp_path: Path
) -> None:
    """Every read cancelled: exit 1 once the list's deadline runs out, saying the link lost
    messages with the counts, never that the vehicle refused."""
    short = replace(paper_mission(), items=paper_mission().items[:5])  # a short deadline
    source = write_mission(short, tmp_path / "short.plan")
    server = _CancelsADownload(MissionType.MISSION, 3, times=math.inf)
    server.lists[MissionType.MISSION] = short.items
    fast = ("--timeout", "0.1", "--retries", "2", "--attempts", "1")
    with PymavlinkVehicle(server=server) as vehicle:
        if command == "upload":
            proc = run("upload", str(source), "--connect", vehicle.url, *fast)
        else:
            proc = run("download", "--out", str(tmp_path / "g.plan"), "--connect", vehicle.url,
                       *fast)  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert "refused" not in proc.stderr, proc.stderr
    assert "MAV_MISSION_OPERATION_CANCELLED" in proc.stderr, proc.stderr
    assert "the link lost messages: " in proc.stderr and "messages sent, " in proc.stderr
    assert server.cancelled > 1  # it was read again, more than once


# ---------------------------------------------------------------------------------------
# Strangers on the link, signing, refusals naming the item.


def _stranger(port: int, stop: threading.Event) -> None:
    """A ground station sharing our system id (255, component 230, MAVProxy's) that keeps
    reading the mission, and another system (77) broadcasting stray mission messages."""
    from pymavlink import mavutil

    neighbour = mavutil.mavlink_connection(
        f"udpout:{LOCALHOST}:{port}", source_system=255, source_component=230
    )
    stranger = mavutil.mavlink_connection(
        f"udpout:{LOCALHOST}:{port}", source_system=77, source_component=1
    )
    try:
        while not stop.is_set():
            neighbour.mav.heartbeat_send(
                dialect.MAV_TYPE_GCS, dialect.MAV_AUTOPILOT_INVALID, 0, 0, 0
            )
            neighbour.mav.mission_request_list_send(1, 1, dialect.MAV_MISSION_TYPE_MISSION)
            for seq in range(3):
                neighbour.mav.mission_request_int_send(1, 1, seq, dialect.MAV_MISSION_TYPE_MISSION)
            stranger.mav.mission_ack_send(0, 0, dialect.MAV_MISSION_ACCEPTED, 0)
            stranger.mav.mission_request_int_send(0, 0, 1, 0)
            stranger.mav.mission_item_int_send(0, 0, 2, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0.0, 0)
            neighbour.recv_msg()
            stranger.recv_msg()
            time.sleep(0.01)
    finally:
        neighbour.close()
        stranger.close()


@pytest.mark.slow
def test_stray_mission_messages_from_strangers_do_not_lock_out_an_upload(
    listening_sitl: tuple[SitlProcess, int], tmp_path: Path
) -> None:
    _, port = listening_sitl
    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    stop = threading.Event()
    thread = threading.Thread(target=_stranger, args=(port, stop), daemon=True)
    thread.start()
    try:
        url = f"udpout:{LOCALHOST}:{port}"
        for _ in range(2):
            up = run("upload", str(source), "--connect", url, "--ignore-params")
            assert up.returncode == 0, up.stdout + up.stderr
            assert "verified; geofence verified" in up.stdout
    finally:
        stop.set()
        thread.join(timeout=5)


@pytest.mark.slow
def test_a_vehicle_that_signs_while_we_do_not_is_named_as_the_likely_cause(
    tmp_path: Path,
) -> None:
    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    with PymavlinkVehicle(signing_key=bytes(range(32))) as vehicle:
        up = run("upload", str(source), "--connect", vehicle.url, *FAST_FLAGS, "--attempts", "1")
    assert up.returncode == 1, up.stderr
    assert "the vehicle signs its messages" in up.stderr and "--signing-key" in up.stderr
    assert up.stdout == ""


class _RefusesItem3(MissionServer):
    def _handle(self, message: MissionMessage, now: float) -> list[MissionMessage]:
        if isinstance(message, MissionItemMessage) and message.item.seq == 3:
            self._incoming = None
            return [MissionAck(result=MissionResult.INVALID_PARAM1)]
        return super()._handle(message, now)


@pytest.mark.slow
def test_a_refusal_names_the_item_it_answers(tmp_path: Path) -> None:
    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    with PymavlinkVehicle(server=_RefusesItem3(timing=Timing(item_timeout_s=0.1))) as vehicle:
        up = run("upload", str(source), "--connect", vehicle.url, *FAST_FLAGS)
    assert up.returncode == 1
    assert "at item 3 (DO_CHANGE_SPEED" not in up.stderr  # item 3 is the first waypoint
    assert "at item 3 (NAV_WAYPOINT; the MISSION_ACK came after seq 3)" in up.stderr, up.stderr
    assert "MAV_MISSION_INVALID_PARAM1" in up.stderr


# ---------------------------------------------------------------------------------------
# Bad link options and unsendable numbers: exit 2 before anything is sent.


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (("--timeout", "inf"), "--timeout"),
        (("--timeout", "nan"), "--timeout"),
        (("--timeout", "0"), "--timeout"),
        (("--timeout", "1e9"), "--timeout"),
        (("--target-system", "300"), "--target-system"),
        (("--target-system", "0"), "--target-system"),
        (("--target-component", "256"), "--target-component"),
        (("--source-component", "0"), "--source-component"),
        (("--retries", "99999999999"), "--retries"),
        (("--connect", "udpout:no-such-host.invalid:14550"), "--connect"),
        (("--connect", "tcp:no-such-host.invalid:5760"), "--connect"),
    ],
)
def test_bad_link_options_are_exit_2_before_any_wait(
    flags: tuple[str, str], named: str, tmp_path: Path
) -> None:
    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    code, out, err = run_cli_forked("upload", str(source), *flags, timeout_s=30)
    assert code == 2, out + err
    assert named in err and "Traceback" not in err
    assert "heartbeat" not in err  # refused before waiting for one


@pytest.mark.parametrize(
    "change",
    [
        {"param1": 1e39},
        {"altitude_m": -1e39},
        {"param3": float("inf")},
    ],
)
def test_a_number_mission_item_int_cannot_carry_is_refused_before_sending(
    change: dict[str, float],
) -> None:
    mission = paper_mission()
    items = list(mission.items)
    items[4] = replace(items[4], **change)
    bad = replace(mission, items=tuple(items))

    class _Nothing:
        def send(self, message: object) -> None:
            raise AssertionError(f"sent {message}")

        def receive(self, deadline: float) -> None:
            return None

    link = RecordingLink(inner=_Nothing())  # type: ignore[arg-type]
    with pytest.raises(UavplanError, match=r"mission item 4") as caught:
        upload_mission(link, bad)
    assert exit_code(caught.value) == 2 and link.sent == []


@pytest.mark.slow
def test_an_unsendable_upload_leaves_the_peer_fit_for_the_next_one(tmp_path: Path) -> None:
    good = paper_mission()
    items = list(good.items)
    items[5] = replace(items[5], param2=1e39)
    bad = write_mission(replace(good, items=tuple(items)), tmp_path / "bad.waypoints")
    rows = write_mission(good, tmp_path / "inf.waypoints").read_text().splitlines()
    fields = rows[1 + 6].split("\t")  # item 6, a waypoint
    fields[8] = "1e999"  # a latitude that reads as inf
    rows[1 + 6] = "\t".join(fields)
    inf = tmp_path / "inf.waypoints"
    inf.write_text("\n".join(rows) + "\n")
    source = write_mission(good, tmp_path / "good.plan")
    with MavsdkAutopilot(timeout_s=MAVSDK_TIMEOUT_S) as autopilot:
        for path in (bad, inf):
            refused = run("upload", str(path), "--connect", autopilot.url, *FAST_FLAGS)
            assert refused.returncode == 2, refused.stdout + refused.stderr
            assert "Traceback" not in refused.stderr and str(path) in refused.stderr
        assert autopilot.uploads == []
        up = run("upload", str(source), "--connect", autopilot.url, *FAST_FLAGS)
        assert up.returncode == 0, up.stderr
        assert "verified" in up.stdout


@pytest.mark.slow
def test_txt_files_are_read_and_written_as_qgc_wpl_110(tmp_path: Path) -> None:
    mission = replace(paper_mission(), fence_circles=())
    waypoints = write_mission(mission, tmp_path / "m.waypoints")
    txt = tmp_path / "m.txt"
    txt.write_text(waypoints.read_text())
    with MavsdkAutopilot(timeout_s=MAVSDK_TIMEOUT_S) as autopilot:
        up = run("upload", str(txt), "--connect", autopilot.url, *FAST_FLAGS)
        assert up.returncode == 0, up.stderr
        back = tmp_path / "back.txt"
        down = run("download", "--connect", autopilot.url, "--out", str(back), *FAST_FLAGS)
        assert down.returncode == 0, down.stderr
    assert back.read_text().startswith("QGC WPL 110")
    copy = back.with_suffix(".waypoints")
    copy.write_text(back.read_text())
    assert len(read_mission(copy).items) == len(mission.items)
    assert autopilot.wait_uploads(1)[-1][:2] == ("SUCCESS", 0)  # reported from its thread
