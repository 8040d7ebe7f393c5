"""The SITL vehicle against real clients on 127.0.0.1: MAVSDK flies the paper mission,
`uavplan upload/download`, MAVProxy's `wp load`/`wp list`, 30 s of garbage, and a second
ground station refused mid-upload; plus the vehicle-side mission protocol on its own."""

from __future__ import annotations

import json
import math
import os
import queue
import random
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightsim.sitl import arduplane, storage
from flightsim.sitl.missions import VehicleMissions
from flightsim.sitl.params import VehicleParams
from flightsim.sitl.storage import stored_mission_item
from flightsim.sitl.telemetry import StatusText
from mission_planner import cli
from mission_planner.atmosphere import tas_from_eas
from mission_planner.errors import UavplanError
from mission_planner.firmware.storage import f32
from mission_planner.link.mavlink import (
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionItemMessage,
    MissionRequest,
    MissionRequestList,
    MissionResult,
)
from mission_planner.link.transfer import Timing
from mission_planner.mission.builder import build_mission_from, write_mission_files
from mission_planner.mission.formats import MissionFormat, read_mission, write_mission
from mission_planner.mission.model import Mission, MissionItem, home_item
from mission_planner.world.scenario_file import load_scenario

from handmade import paper_zigzag_m
from peers import LOCALHOST, SitlProcess, free_udp_port

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "missions" / "paper.yaml"
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")
SPEEDUP = 50.0


@pytest.fixture(scope="module")
def paper_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The paper zig-zag exported as the exporter writes it: (.plan, .waypoints)."""
    scenario = load_scenario(SCENARIO)
    mission = build_mission_from(scenario, paper_zigzag_m(scenario))
    folder = tmp_path_factory.mktemp("paper")
    plan, waypoints = folder / "mission.plan", folder / "mission.waypoints"
    write_mission(mission, plan)
    write_mission(mission, waypoints)
    return plan, waypoints


class Sitl(SitlProcess):
    """`uavplan sitl` as a child process on a free UDP port of 127.0.0.1.

    By default in ArduPilot SITL's direction: the vehicle sends to the port and one ground
    station listens there (`url`, `udpin:`). With `listen=True` the vehicle listens on the
    port instead and answers every station that sends to it (`url` is then `udpout:`):
    for tests with several stations, or that flood its port. `connect=None` leaves the
    vehicle its default URL (`port` is then 14550)."""

    def __init__(
        self,
        out: Path | None,
        *extra: str,
        listen: bool = False,
        connect: str | None = "",
        ready: str = "ready:",
    ) -> None:
        self.port = free_udp_port() if connect is not None else 14550
        here, there = ("udpout", "udpin") if listen else ("udpin", "udpout")
        self.url = f"{here}:{LOCALHOST}:{self.port}"  # the ground station's side
        if connect == "":
            connect = f"{there}:{LOCALHOST}:{self.port}"
        super().__init__(SCENARIO, connect, *extra, speedup=SPEEDUP, out=out, ready=ready)


@pytest.fixture
def start_sitl() -> Iterator[type[Sitl]]:
    started: list[Sitl] = []

    def start(
        out: Path | None = None,
        *extra: str,
        listen: bool = False,
        connect: str | None = "",
        ready: str = "ready:",
    ) -> Sitl:
        vehicle = Sitl(out, *extra, listen=listen, connect=connect, ready=ready)
        started.append(vehicle)
        return vehicle

    yield start  # type: ignore[misc]
    for vehicle in started:
        if vehicle.proc.poll() is None:
            vehicle.stop()


def uavplan(monkeypatch: pytest.MonkeyPatch, *argv: str) -> int:
    return cli.main(list(argv))


def same_mission(
    a: tuple[MissionItem, ...], b: tuple[MissionItem, ...], *, deg_tol: float = 2e-7
) -> bool:
    """Equal item by item within MAVLink's precision, seq 0 (the vehicle's home) aside."""
    return len(a) == len(b) and all(
        x.same_as(y, deg_tol=deg_tol) for x, y in zip(a[1:], b[1:], strict=True)
    )


def gcs(port: int, system_id: int = 250):  # type: ignore[no-untyped-def]
    """A pymavlink ground station sending to a listening vehicle's port, after its first
    heartbeat."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(
        f"udpout:{LOCALHOST}:{port}", source_system=system_id, source_component=190
    )
    conn.mav.heartbeat_send(6, 8, 0, 0, 0)
    assert conn.wait_heartbeat(timeout=10) is not None
    return conn


def recv(conn, kind: str | list[str], timeout_s: float = 10.0, **match):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if msg is not None and all(getattr(msg, k) == v for k, v in match.items()):
            return msg
    raise AssertionError(f"no {kind} {match or ''} within {timeout_s} s")


def command(conn, cmd: int, *params: float) -> int:  # type: ignore[no-untyped-def]
    p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    return int(recv(conn, "COMMAND_ACK", command=cmd).result)


# ---------------------------------------------------------------------------------------
# The vehicle-side mission protocol, message by message.

HOME = MissionItem(seq=0, frame=0, command=16, latitude_deg=47.4, longitude_deg=8.5,
                   altitude_m=500.0)  # fmt: skip
A, B = (255, 190), (250, 190)


def waypoint(seq: int, lat: float = 47.41, **changes: float) -> MissionItem:
    item = MissionItem(seq=seq, frame=3, command=16, latitude_deg=lat, longitude_deg=8.51,
                       altitude_m=100.0 + seq)  # fmt: skip
    return replace(item, **changes)  # type: ignore[arg-type]


def served() -> VehicleMissions:
    return VehicleMissions(home=HOME, timing=Timing(item_timeout_s=0.1, retries=2), capacity=20)


def upload(server: VehicleMissions, items: list[MissionItem], sender=A, mission_type=0) -> list:  # type: ignore[no-untyped-def]
    replies = server.handle(MissionCount(count=len(items), mission_type=mission_type), sender, 0.0)
    for item in items:
        message = MissionItemMessage(item=item, mission_type=mission_type)
        replies += server.handle(message, sender, 0.0)
    return replies


def test_a_complete_upload_is_committed_with_the_vehicle_home_at_seq_0() -> None:
    server = served()
    items = [waypoint(0, lat=1.0), waypoint(1), waypoint(2)]
    replies = upload(server, items)
    assert replies[-1] == (MissionAck(result=MissionResult.ACCEPTED), A)
    assert [r[0] for r in replies[:-1]] == [MissionRequest(seq=s) for s in range(3)]
    assert server.mission == (HOME, items[1], items[2])
    assert server.handle(MissionRequestList(), B, 0.0) == [(MissionCount(count=3), B)]


@pytest.mark.parametrize(
    ("bad", "result"),
    [
        (
            waypoint(1, frame=1),
            MissionResult.UNSUPPORTED_FRAME,
        ),  # MAV_FRAME_LOCAL_NED for a waypoint
        (waypoint(1, frame=40), MissionResult.UNSUPPORTED_FRAME),
        (waypoint(1, command=31337), MissionResult.UNSUPPORTED),
        (
            waypoint(1, command=5003),
            MissionResult.UNSUPPORTED,
        ),  # a fence circle in the mission list
        (waypoint(1, lat=91.0), MissionResult.INVALID_PARAM5_X),
        (waypoint(1, altitude_m=83000.0), MissionResult.INVALID_PARAM7),  # 24-bit altitude
        (
            waypoint(1, command=178, param2=math.nan),
            MissionResult.INVALID_PARAM2,
        ),  # AP_Mission::sanity_check_params
        (waypoint(1, command=82), MissionResult.UNSUPPORTED),  # ArduPlane takes no splines
    ],
)
def test_a_bad_item_ends_the_upload_with_its_result_and_keeps_the_old_mission(
    bad: MissionItem, result: int
) -> None:
    server = served()
    upload(server, [HOME, waypoint(1)])
    before = server.mission
    replies = upload(server, [HOME, bad, waypoint(2)])
    assert (MissionAck(result=result), A) in replies
    assert server.mission == before
    assert server.uploading is None


def test_wrong_sequence_and_counts_get_their_result_codes() -> None:
    server = served()
    assert server.handle(MissionCount(count=21), A, 0.0) == [
        (MissionAck(result=MissionResult.NO_SPACE), A),
        (StatusText(severity=4, text="Only 20 items are supported"), (0, 0)),
    ]
    assert server.handle(MissionCount(count=3, mission_type=7), A, 0.0) == [
        (MissionAck(result=MissionResult.UNSUPPORTED, mission_type=7), A)
    ]
    server.handle(MissionCount(count=3), A, 0.0)
    server.handle(MissionItemMessage(item=HOME), A, 0.0)
    # Skipping ahead is an error the station hears about; a repeat is ignored.
    skipped = server.handle(MissionItemMessage(item=waypoint(2)), A, 0.0)
    assert skipped == [(MissionAck(result=MissionResult.INVALID_SEQUENCE), A)]
    assert server.handle(MissionItemMessage(item=HOME), A, 0.0) == []
    assert server.handle(MissionRequest(seq=5), A, 0.0) == [
        (MissionAck(result=MissionResult.INVALID_SEQUENCE), A)
    ]


def test_a_silent_upload_is_cancelled_after_the_retries() -> None:
    server = served()
    server.handle(MissionCount(count=2), A, 0.0)
    requests = [server.poll(t / 10) for t in range(1, 5)]
    assert [r for r in requests if r][:2] == [[(MissionRequest(seq=0), A)]] * 2
    assert requests[-1] == [(MissionAck(result=MissionResult.OPERATION_CANCELLED), A)]
    assert server.mission == (HOME,)


def test_a_second_station_is_denied_while_an_upload_runs() -> None:
    server = served()
    server.handle(MissionCount(count=2), A, 0.0)
    assert server.handle(MissionCount(count=1), B, 0.0) == [
        (MissionAck(result=MissionResult.DENIED), B)
    ]
    assert server.handle(MissionClearAll(), B, 0.0) == [
        (MissionAck(result=MissionResult.DENIED), B)
    ]
    assert server.handle(MissionItemMessage(item=waypoint(0)), B, 0.0) == []
    server.handle(MissionItemMessage(item=HOME), A, 0.0)
    assert server.handle(MissionItemMessage(item=waypoint(1, lat=2.0)), B, 0.0) == []
    done = server.handle(MissionItemMessage(item=waypoint(1)), A, 0.0)
    assert done == [(MissionAck(result=MissionResult.ACCEPTED), A)]
    assert server.mission == (HOME, waypoint(1))
    assert server.refused == 2


_message = st.one_of(
    st.builds(lambda n: ("count", n), st.integers(0, 4)),
    st.builds(lambda s: ("item", s), st.integers(0, 4)),
    st.just(("clear", 0)),
    st.just(("poll", 0)),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([A, B]), _message), max_size=40))
def test_no_interleaving_of_two_stations_commits_a_mixed_mission(steps) -> None:  # type: ignore[no-untyped-def]
    """Each station's items carry its own latitude; whatever the order of arrival, a
    committed mission holds one station's items only, all of one upload's count."""
    server = served()
    now = 0.0
    for sender, (kind, n) in steps:
        now += 0.05
        lat = 10.0 if sender == A else 20.0
        if kind == "count":
            server.handle(MissionCount(count=n), sender, now)
        elif kind == "item":
            item = HOME if n == 0 else waypoint(n, lat=lat)
            server.handle(MissionItemMessage(item=item), sender, now)
        elif kind == "clear":
            server.handle(MissionClearAll(), sender, now)
        else:
            server.poll(now)
        body = server.mission[1:]
        assert server.mission[0] == HOME
        assert len({item.latitude_deg for item in body}) <= 1
        assert [item.seq for item in body] == list(range(1, len(body) + 1))


# ---------------------------------------------------------------------------------------
# Real clients against the vehicle process.


def _mavsdk_items(mission: Mission) -> list:  # type: ignore[type-arg]
    """The mission's items as MAVSDK's MissionRaw takes them."""
    from mavsdk.plugins.mission_raw import MissionItem as RawItem

    return [
        RawItem(
            seq=it.seq,
            frame=it.frame,
            command=it.command,
            current=int(it.current),
            autocontinue=int(it.autocontinue),
            param1=it.param1,
            param2=it.param2,
            param3=it.param3,
            param4=it.param4,
            x=round(it.latitude_deg * (1 if it.frame == 2 else 1e7)),
            y=round(it.longitude_deg * (1 if it.frame == 2 else 1e7)),
            z=it.altitude_m,
            mission_type=0,
        )
        for it in mission.items
    ]


@pytest.mark.slow
def test_mavsdk_flies_the_paper_mission_to_completion(
    start_sitl, paper_files: tuple[Path, Path], tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    import mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission_raw import MissionRaw
    from mavsdk.plugins.telemetry import Telemetry

    out = tmp_path / "flown"
    # The parameters the mission relies on (mission.param), as `upload --apply-params`
    # would set them: with ArduPlane's defaults the legs are not the ones planned.
    scenario = load_scenario(SCENARIO)
    mission = read_mission(paper_files[0])
    _, params = write_mission_files(
        mission, scenario, tmp_path / "with-params.plan", format=MissionFormat.PLAN
    )
    vehicle = start_sitl(out, "--params", str(params))
    items = _mavsdk_items(mission)
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    ground = mavsdk.Mavsdk(config)
    try:
        # The vehicle sends to the port, as ArduPilot SITL does; MAVSDK listens there.
        assert int(ground.add_any_connection(f"udpin://{LOCALHOST}:{vehicle.port}")) == 0
        system = ground.first_autopilot(10.0)
        assert system is not None
        raw, telemetry, action = MissionRaw(system), Telemetry(system), Action(system)
        raw.upload_mission(items)
        downloaded = raw.download_mission()
        assert [(d.seq, d.command, d.x, d.y) for d in downloaded[1:]] == [
            (i.seq, i.command, i.x, i.y) for i in items[1:]
        ]
        progress: list[tuple[int, int]] = []
        raw.subscribe_mission_progress(lambda p, _ud=None: progress.append((p.current, p.total)))
        start = telemetry.position()
        while math.isnan(start.latitude_deg) and time.monotonic() < time.monotonic() + 10:
            time.sleep(0.1)
            start = telemetry.position()
        action.arm()
        raw.start_mission()
        track = []
        deadline = time.monotonic() + 300  # 760 s of flight: 15 s at 50x, more when loaded
        done = (len(items), len(items))
        while time.monotonic() < deadline and not (progress and progress[-1] == done):
            time.sleep(0.2)
            track.append(telemetry.position())
        assert progress and progress[-1] == (len(items), len(items)), progress[-5:]
        finished = time.monotonic() + 5
        while not raw.is_mission_finished() and time.monotonic() < finished:
            time.sleep(0.1)
        assert raw.is_mission_finished()
        # Progress went up item by item, and the aircraft really went to the goal.
        currents = [c for c, _ in progress]
        assert currents == sorted(currents)
        goal = mission.items[-1]
        end = track[-1]
        assert abs(end.latitude_deg - goal.latitude_deg) < 0.01  # ~1 km: circling the goal
        assert abs(end.longitude_deg - goal.longitude_deg) < 0.015
        assert abs(start.latitude_deg - goal.latitude_deg) > 0.03
        # From the runway at home (497.5 m) up to the mission's 1500 m, as validate flies it.
        home = mission.planned_home
        assert abs(start.absolute_altitude_m - home.altitude_m) < 5.0
        assert max(p.absolute_altitude_m for p in track) > 1400
    finally:
        ground.destroy()
    vehicle.wait_for("wrote")
    assert vehicle.stop() == 0
    report = json.loads((out / "validation.json").read_text())
    assert report["completed"] is True
    assert report["waypoints_reached"] == report["waypoints_total"] == 8
    assert report["threat_exposure"]["seconds_inside"] == 0.0
    assert report["cross_track_error_m"]["mean"] <= 5.0
    assert report["speedup"] == SPEEDUP
    assert (out / "flight.csv").read_text().startswith("time_s,latitude_deg")


@pytest.mark.slow
def test_uavplan_upload_verifies_and_download_reads_back(
    start_sitl, paper_files: tuple[Path, Path], tmp_path: Path, monkeypatch, capsys
) -> None:  # type: ignore[no-untyped-def]
    vehicle = start_sitl()
    plan, _ = paper_files
    assert uavplan(monkeypatch, "upload", str(plan), "--connect", vehicle.url) == 0
    assert "verified; geofence verified" in capsys.readouterr().out
    back = tmp_path / "back.plan"
    assert uavplan(monkeypatch, "download", "--connect", vehicle.url, "--out", str(back)) == 0
    sent, got = read_mission(plan), read_mission(back)
    assert same_mission(sent.items, got.items)
    assert got.items[0].same_as(home_item(sent.planned_home))
    assert len(got.fence_circles) == len(sent.fence_circles) == 6
    assert vehicle.stop() == 0


def _port_is_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


@pytest.mark.slow
def test_the_documented_session_needs_no_urls(
    start_sitl, paper_files: tuple[Path, Path], monkeypatch, capsys
) -> None:  # type: ignore[no-untyped-def]
    """docs/sitl.md: `uavplan sitl` sends to UDP 14550 as ArduPilot SITL does, and
    `uavplan upload FILE` listens there as QGroundControl and MAVProxy do."""
    if not _port_is_free(14550):
        pytest.skip("UDP 14550 is taken on this machine (a ground station running?)")
    vehicle = start_sitl(connect=None)
    assert "on udpout:127.0.0.1:14550 " in "".join(vehicle.output)
    plan, _ = paper_files
    assert uavplan(monkeypatch, "upload", str(plan)) == 0
    assert "verified; geofence verified" in capsys.readouterr().out
    assert vehicle.stop() == 0


@pytest.mark.slow
def test_mavproxy_loads_a_waypoints_file_and_lists_it_back(
    start_sitl, paper_files: tuple[Path, Path], tmp_path: Path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    """MAVProxy driven through its stdin, one command once the last one finished."""
    vehicle = start_sitl()
    _, waypoints = paper_files
    proxy = subprocess.Popen(
        [str(MAVPROXY), f"--master=udpin:{LOCALHOST}:{vehicle.port}", "--mav20",
         "--default-modules=wp,mode", f"--state-basedir={tmp_path}"],
        cwd=tmp_path, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    lines: queue.Queue[str] = queue.Queue()
    seen: list[str] = []

    def read() -> None:
        assert proxy.stdout is not None
        for line in proxy.stdout:
            seen.append(line)
            lines.put(line)

    threading.Thread(target=read, daemon=True).start()

    def expect(text: str, timeout_s: float = 20) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                if text in lines.get(timeout=0.1):
                    return
            except queue.Empty:
                continue
        raise AssertionError(f"MAVProxy never said {text!r}:\n{''.join(seen)}")

    def say(text: str) -> None:
        assert proxy.stdin is not None
        proxy.stdin.write(text + "\n")
        proxy.stdin.flush()

    try:
        expect("online system 1")
        expect("Mode MANUAL")  # MAVProxy names our custom_mode as ArduPlane's
        say(f"wp load {waypoints}")
        expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        say("wp list")
        # MAVProxy saves every item it listed: the file's rows less its header.
        rows = len(Path(waypoints).read_text().splitlines())
        expect(f"Saved {rows - 1} waypoints")
        say("mode LOITER")
        expect("DO_SET_MODE: ACCEPTED")
        expect("Mode LOITER")
    finally:
        if proxy.stdin is not None:
            proxy.stdin.close()
        proxy.terminate()
        proxy.wait(timeout=10)
    # Its `wp list` rows ("16 3 47.4310213000 8.5548726000 882.500000 p1=..."), wherever
    # they fall: another thread of MAVProxy's may print on the same line.
    row = re.compile(r"\b(?:16|17|22|178) \d+ -?\d+\.\d{10} -?\d+\.\d{10} -?\d+\.\d{6} p1=")
    listed = row.findall("".join(seen))
    assert len(listed) == 11, "".join(seen)
    # What MAVProxy saved from its `wp list` is the file it loaded, as ArduPlane stores it
    # (DO_CHANGE_SPEED in frame 0, altitudes in whole centimetres): equal by its rules.
    saved = tmp_path / "listed.waypoints"
    saved.write_text((tmp_path / "way.txt").read_text())
    original = read_mission(waypoints)
    listed_items = read_mission(saved).items
    kept = tuple(stored_mission_item(item) for item in original.items)
    assert same_mission(listed_items, kept, deg_tol=1e-6)  # MAVProxy writes 6 decimals
    speed = next(i for i in listed_items if i.command == 178)
    assert speed.frame == 0  # not the file's 2: what the vehicle keeps
    ours = tmp_path / "ours.waypoints"
    assert uavplan(monkeypatch, "download", "--connect", vehicle.url, "--out", str(ours)) == 0
    assert same_mission(read_mission(ours).items, original.items)
    assert vehicle.stop() == 0


def _garbage(port: int, stop: threading.Event, seed: int) -> int:
    """Random datagrams, MAVLink frames with bad checksums, truncated frames, and
    well-formed messages out of context (stray items, counts never followed up, random
    payloads under real message ids) from several sockets; returns how many were sent."""

    os.environ["MAVLINK20"] = "1"
    from pymavlink.dialects.v20 import ardupilotmega as dialect

    rng = random.Random(seed)
    senders = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(3)]
    mav = dialect.MAVLink(None, srcSystem=77, srcComponent=1)
    # No random payloads under the ids that write a mission (MISSION_ITEM, _COUNT,
    # _CLEAR_ALL, _ITEM_INT): a count of 1 and an item 0 from one sender would be a
    # genuine upload, not garbage. Stray items below never carry seq 0 for that reason.
    ids = [i for i in dialect.mavlink_map if i not in (39, 44, 45, 73)]
    sent = 0
    while not stop.is_set():
        kind = rng.random()
        if kind < 0.25:
            data = rng.randbytes(rng.randint(1, 300))
        elif kind < 0.6:
            msg_id = rng.choice(ids)
            cls = dialect.mavlink_map[msg_id]
            payload = rng.randbytes(rng.randint(0, 255))
            header = bytes([0xFD, len(payload), 0, 0, rng.randint(0, 255), rng.randint(1, 255), 1])
            body = header + msg_id.to_bytes(3, "little") + payload
            crc = rng.randint(0, 65535) if rng.random() < 0.5 else None
            if crc is None:  # a correct checksum over a random payload
                from pymavlink.generator.mavcrc import x25crc

                check = x25crc(body[1:])
                check.accumulate(bytes([cls.crc_extra]))
                crc = check.crc
            data = body + crc.to_bytes(2, "little")
            if rng.random() < 0.2:
                data = data[: rng.randint(1, len(data))]
        elif kind < 0.8:
            item = dialect.MAVLink_mission_item_int_message(
                1, 1, rng.randint(1, 30), 3, 16, 0, 1, 0, 0, 0, 0,
                rng.randint(-900000000, 900000000), rng.randint(-1800000000, 1800000000),
                rng.uniform(0, 1000), 0,
            )  # fmt: skip
            data = item.pack(mav)
        elif kind < 0.85:
            data = dialect.MAVLink_mission_count_message(1, 1, rng.randint(1, 30), 0).pack(mav)
        else:
            data = dialect.MAVLink_mission_request_int_message(1, 1, rng.randint(0, 40), 0).pack(
                mav
            )
        rng.choice(senders).sendto(data, (LOCALHOST, port))
        sent += 1
        if sent % 50 == 0:
            time.sleep(0.005)  # a flood, but one that leaves the machine usable for others
    for sock in senders:
        sock.close()
    return sent


@pytest.mark.slow
def test_thirty_seconds_of_garbage_neither_crash_it_nor_touch_the_mission(
    start_sitl, paper_files: tuple[Path, Path], tmp_path: Path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    vehicle = start_sitl(listen=True)  # the flood and a second station send to it
    plan, _ = paper_files
    assert uavplan(monkeypatch, "upload", str(plan), "--connect", vehicle.url) == 0
    stop = threading.Event()
    counts: list[int] = []
    flood = threading.Thread(target=lambda: counts.append(_garbage(vehicle.port, stop, seed=7)))
    flood.start()
    try:
        conn = gcs(vehicle.port)
        heartbeats = 0
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is not None:
                heartbeats += 1
        conn.close()
    finally:
        stop.set()
        flood.join()
    assert vehicle.proc.poll() is None, "".join(vehicle.output)
    assert heartbeats >= 20  # 1 Hz throughout, give or take a loaded machine
    assert counts and counts[0] > 1000
    back = tmp_path / "after.plan"
    # Garbage that parses as a MISSION_COUNT opens an upload from a stranger, which the
    # vehicle (as ArduPilot does) lets no one else read over until it times out.
    wait = time.monotonic() + 30.0
    while (
        code := uavplan(monkeypatch, "download", "--connect", vehicle.url, "--out", str(back))
    ) != 0 and time.monotonic() < wait:
        time.sleep(1.0)
    assert code == 0
    assert same_mission(read_mission(back).items, read_mission(plan).items)
    assert vehicle.stop() == 0


@pytest.mark.slow
def test_a_second_ground_station_is_refused_mid_upload_and_not_mixed_in(
    start_sitl, paper_files: tuple[Path, Path], tmp_path: Path, monkeypatch, capsys
) -> None:  # type: ignore[no-untyped-def]
    vehicle = start_sitl(listen=True)  # two stations at once
    first = gcs(vehicle.port, system_id=250)
    mine = [waypoint(seq, lat=47.40 + seq * 1e-3) for seq in range(4)]
    first.mav.mission_count_send(1, 1, len(mine), 0)
    request = recv(first, "MISSION_REQUEST_INT", seq=0)
    assert request.target_system == 250
    # Another station's upload, while ours waits for item 0: refused, not mixed in.
    plan, _ = paper_files
    code = uavplan(monkeypatch, "upload", str(plan), "--connect", vehicle.url, "--timeout", "0.5")
    assert code == 1
    assert "MAV_MISSION_DENIED" in capsys.readouterr().err
    for item in mine:
        fields = (item.seq, item.frame, item.command, 0, 1, 0.0, 0.0, 0.0, 0.0,
                  round(item.latitude_deg * 1e7), round(item.longitude_deg * 1e7),
                  item.altitude_m, 0)  # fmt: skip
        first.mav.mission_item_int_send(1, 1, *fields)
        if item.seq < len(mine) - 1:
            recv(first, "MISSION_REQUEST_INT", seq=item.seq + 1)
    assert recv(first, "MISSION_ACK").type == MissionResult.ACCEPTED
    first.close()
    back = tmp_path / "held.waypoints"
    assert uavplan(monkeypatch, "download", "--connect", vehicle.url, "--out", str(back)) == 0
    held = read_mission(back).items
    assert len(held) == 4
    assert all(a.same_as(b) for a, b in zip(held[1:], mine[1:], strict=True))
    # Once that upload is over, the other station's goes through.
    assert uavplan(monkeypatch, "upload", str(plan), "--connect", vehicle.url) == 0
    assert vehicle.stop() == 0


@pytest.mark.slow
def test_modes_commands_and_telemetry_and_a_clean_stop_mid_flight(
    start_sitl, paper_files: tuple[Path, Path], tmp_path: Path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "partial"
    # The flight (from the runway) takes 30 s at 25x: time to look. Two stations (pymavlink
    # and uavplan).
    vehicle = start_sitl(out, "--speedup", "25", listen=True)
    conn = gcs(vehicle.port)
    beat = recv(conn, "HEARTBEAT", type=1)
    assert (beat.autopilot, beat.custom_mode, beat.base_mode & 128) == (3, 0, 0)  # MANUAL
    for kind in ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYS_STATUS", "HOME_POSITION",
                 "MISSION_CURRENT"):  # fmt: skip
        recv(conn, kind)
    assert command(conn, 176, 1, 10) == 4  # AUTO without a mission: MAV_RESULT_FAILED
    assert command(conn, 176, 1, 5) == 3  # FBWA needs a pilot: MAV_RESULT_UNSUPPORTED
    assert command(conn, 31000) == 3
    plan, _ = paper_files
    assert uavplan(monkeypatch, "upload", str(plan), "--connect", vehicle.url) == 0
    assert command(conn, 224, 99) == 4  # no item 99
    assert command(conn, 400, 1) == 0
    armed = recv(conn, "HEARTBEAT", type=1)
    # Armed on the ground is STANDBY: ArduPlane says ACTIVE only once is_flying().
    assert (armed.base_mode & 128, armed.system_status) == (128, 3)
    assert command(conn, 300) == 0  # MISSION_START
    reached = recv(conn, "MISSION_ITEM_REACHED", timeout_s=180, seq=4)
    assert reached is not None
    assert recv(conn, "HEARTBEAT", type=1).custom_mode == 10
    assert command(conn, 400, 0) == 4  # no disarming in the air
    assert recv(conn, "HEARTBEAT", type=1).system_status == 4  # flying: ACTIVE
    assert command(conn, 176, 1, 12) == 0  # LOITER stops the mission (ModeAuto::_exit)
    # MISSION_STATE_NOT_STARTED, as AP_Mission's MISSION_STOPPED; total without home.
    items = len(read_mission(plan).mission_items)
    assert recv(conn, "MISSION_CURRENT", mission_state=2).total == items
    assert command(conn, 176, 1, 10) == 0  # AUTO resumes it
    recv(conn, "MISSION_CURRENT", mission_state=3)
    conn.close()
    assert vehicle.stop(signal.SIGINT) == 0  # Ctrl-C mid-flight
    assert "stopped" in "".join(vehicle.output)
    report = json.loads((out / "validation.json").read_text())
    assert report["completed"] is False
    assert 0 < report["waypoints_reached"] < report["waypoints_total"]
    assert len((out / "flight.csv").read_text().splitlines()) > 10


@pytest.mark.slow
def test_loiter_and_rtl_circle_and_auto_then_finishes_the_mission(tmp_path: Path) -> None:
    """In process, on a simulated clock: LOITER circles where it was, RTL circles home,
    both at the altitude held and by the flight model's own loiter law; AUTO resumes and
    the mission completes."""
    from flightsim.settings import SimulationSpec
    from flightsim.sitl import PlaneMode, SitlOptions, SitlVehicle
    from mission_planner.link.mavlink import Command, Received

    scenario = load_scenario(SCENARIO)
    mission = build_mission_from(scenario, paper_zigzag_m(scenario))
    # Booted at once, RTL at the altitude held (ArduPlane's RTL_ALTITUDE -1), and circles
    # of 400 m (WP_LOITER_RAD; RTL_RADIUS 0 takes it too): ArduPlane's 60 m would need 70
    # degrees of bank at 45 m/s, and the L1 loiter would fly it wider than asked.
    params = {"RTL_ALTITUDE": -1.0, "WP_LOITER_RAD": 400.0, "NAVL1_LIM_BANK": 30.0}
    options = SitlOptions(speedup=20.0, out_dir=tmp_path, boot_s=0.0, params=params)
    vehicle = SitlVehicle(
        scenario, SimulationSpec(aircraft="c172p"), options, say=lambda _text: None
    )
    clock = [time.monotonic()]

    def send(message) -> list:  # type: ignore[no-untyped-def]
        return vehicle.handle(Received(message=message, system_id=255, component_id=190), 0.0)

    def mode(custom: int) -> int:
        ack = send(Command(command=176, params=(1.0, float(custom), 0, 0, 0, 0, 0)))[-1][0]
        return int(ack.result)

    def fly(sim_s: float, until=lambda: False) -> list[tuple[float, float, float]]:  # type: ignore[no-untyped-def]
        flight = vehicle.flight
        assert flight is not None
        end, track = flight.time_s + sim_s, []
        while flight.time_s < end and not until():
            clock[0] += 0.05  # 1 s of flight per call at 20x
            vehicle.advance(clock[0])
            track.append(vehicle._position_local())
        return track

    send(MissionCount(count=len(mission.items)))
    for item in mission.items:
        send(MissionItemMessage(item=item))
    assert send(Command(command=400, params=(1.0, 0, 0, 0, 0, 0, 0)))[-1][0].result == 0
    assert mode(PlaneMode.AUTO) == 0
    while vehicle.flight is None:  # its set-up (the runway heading) is worked out first
        time.sleep(0.01)
        clock[0] += 0.05
        vehicle.advance(clock[0])
    fly(700, until=lambda: vehicle.reached_seq >= 5)  # the take-off, the climb, two legs
    assert vehicle.reached_seq == 5
    flight = vehicle.flight
    assert flight is not None
    for custom, centre in ((PlaneMode.LOITER, None), (PlaneMode.RTL, (0.0, 0.0))):
        here = vehicle._position_local()
        assert mode(custom) == 0
        circle = flight.auto.mode_target
        assert circle is not None
        assert (circle.x_m, circle.y_m) == pytest.approx(centre or here[:2])
        assert circle.z_m == pytest.approx(here[2])  # the altitude held
        assert vehicle._mission_current().mission_state == 2  # stopped: NOT_STARTED
        last = fly(400)[-60:]
        radius = flight.auto.loiter_radius_m
        assert radius == pytest.approx(400.0)  # NAVL1_LIM_BANK 30: flyable, not scaled
        radii = [math.hypot(x - circle.x_m, y - circle.y_m) for x, y, _ in last]
        assert all(abs(r - radius) < 15.0 for r in radii)
        assert all(abs(z - circle.z_m) < 5.0 for _, _, z in last)
    assert mode(PlaneMode.AUTO) == 0
    assert flight.auto.mode_target is None
    fly(900, until=lambda: vehicle._mission_done)
    assert flight.completed
    assert vehicle.reached_seq == len(mission.items) - 1
    report = json.loads((tmp_path / "validation.json").read_text())
    assert report["completed"] and report["waypoints_reached"] == report["waypoints_total"]


# ---------------------------------------------------------------------------------------
# As ArduPlane: its parameters, what it stores, how it flies them, its boot and its clock
# (each rule's ArduPilot source is in docs/sitl.md).

ARDUPLANE_DEFAULTS = [  # name, MAV_PARAM_TYPE (2 INT8, 4 INT16, 9 REAL32), 4.7-dev default
    ("AIRSPEED_MIN", 4, 9.0),
    ("AIRSPEED_MAX", 4, 22.0),
    ("AIRSPEED_CRUISE", 9, 12.0),
    ("ROLL_LIMIT_DEG", 9, 45.0),
    ("PTCH_LIM_MAX_DEG", 9, 20.0),
    ("PTCH_LIM_MIN_DEG", 9, -25.0),
    ("WP_RADIUS", 4, 90.0),
    ("WP_LOITER_RAD", 4, 60.0),
    ("RTL_RADIUS", 4, 0.0),
    ("RTL_ALTITUDE", 9, 100.0),
    ("FENCE_ENABLE", 2, 0.0),
    ("FENCE_TYPE", 2, 4.0),
    ("FENCE_ACTION", 2, 1.0),
    ("NAVL1_LIM_BANK", 9, 0.0),
    ("MAV_SYSID", 4, 1.0),
    ("MAV_GCS_SYSID", 4, 255.0),
]


@pytest.mark.parametrize(("name", "param_type", "default"), ARDUPLANE_DEFAULTS)
def test_parameters_have_arduplanes_names_types_and_defaults(
    name: str, param_type: int, default: float
) -> None:
    params = VehicleParams()
    assert (params.get(name), params.type_of(name)) == (default, param_type)
    index = params.index(name)
    assert index is not None and params.names()[index] == name
    assert len(params) == len(params.names()) == len(set(params.names()))


def test_the_names_arduplane_retired_are_unknown() -> None:
    params = VehicleParams()
    for old in ("ARSPD_FBW_MIN", "ARSPD_FBW_MAX", "TRIM_ARSPD_CM", "LIM_ROLL_CD",
                "ALT_HOLD_RTL", "SYSID_THISMAV", "SYSID_MYGCS"):  # fmt: skip
        assert params.get(old) is None and params.set(old, 1.0) is None and old not in params
    with pytest.raises(UavplanError, match="no parameter ARSPD_FBW_MAX"):
        VehicleParams({"ARSPD_FBW_MAX": 30.0})


@pytest.mark.parametrize(
    ("name", "value", "stored"),
    [
        ("WP_RADIUS", 2.9999998, 3.0),  # set_float adds 0.01 before truncating
        ("WP_RADIUS", 89.98, 89.0),
        ("WP_RADIUS", -3.5, -3.0),  # towards zero
        ("WP_RADIUS", 1e9, 32767.0),  # clamped to int16
        ("FENCE_TYPE", 300.0, 127.0),  # and int8
        ("FENCE_TYPE", -300.0, -128.0),
        ("AIRSPEED_CRUISE", 0.1, float(np.float32(0.1))),  # a float32
        ("ROLL_LIMIT_DEG", 95.0, 95.0),  # @Range is for ground stations: no clamp
        ("AIRSPEED_MAX", math.nan, None),  # ignored
        ("AIRSPEED_MAX", math.inf, None),
    ],
)
def test_a_value_is_stored_as_ap_param_set_float_stores_it(
    name: str, value: float, stored: float | None
) -> None:
    params = VehicleParams()
    before = params.get(name)
    assert params.set(name, value) == stored
    assert params.get(name) == (before if stored is None else stored)


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from([n for n, _, _ in ARDUPLANE_DEFAULTS]),
    st.floats(min_value=-1e6, max_value=1e6, allow_nan=False),
)
def test_a_stored_value_stores_as_itself(name: str, value: float) -> None:
    params = VehicleParams()
    stored = params.set(name, value)
    assert stored is not None and params.set(name, stored) == stored
    if params.type_of(name) != 9:
        assert stored == math.trunc(stored)


def wp(**changes: float) -> MissionItem:
    return waypoint(1, **changes)


@pytest.mark.parametrize(
    ("sent", "read_back"),
    [
        (  # no location: frame 0 (MAV_FRAME_GLOBAL), no x/y/z; speed type a byte
            replace(wp(command=178, frame=2, param1=0.7, param2=41.7, param3=-1.0), altitude_m=5.0),
            MissionItem(seq=1, frame=0, command=178, param2=f32(41.7), param3=-1.0),
        ),
        (  # one byte each for acceptance radius and pass-by; no hold time; INT frame not kept
            wp(frame=6, param1=5.0, param2=300.0, param3=2.7, altitude_m=123.456),
            wp(frame=3, param2=255.0, param3=2.0, altitude_m=f32(123.45)),
        ),
        (wp(altitude_m=-1.999), wp(altitude_m=f32(-1.99))),  # whole cm, truncated
        (wp(altitude_m=882.5), wp(altitude_m=882.5)),
        (  # MAV_FRAME_MISSION: an absolute altitude; x and y the plain integers it carries,
            # kept as a location's 1e-7 degrees
            wp(frame=2, latitude_deg=47.0, longitude_deg=8.0),
            wp(frame=0, latitude_deg=47 / 1e7, longitude_deg=8 / 1e7),
        ),
        (wp(frame=11), wp(frame=10)),
        (wp(param4=math.nan), wp()),  # the yaw is not kept
        (wp(command=17, param3=-429.7), wp(command=17, param3=-429.0)),  # uint16, sign apart
        (wp(command=18, param1=2.5, param3=305.0), wp(command=18, param1=2.0, param3=300.0)),
        (wp(command=18, param3=-42.0, param4=3.0), wp(command=18, param3=-42.0, param4=1.0)),
        (wp(command=19, param1=30.9, param3=-5.0), wp(command=19, param1=30.0, param3=-1.0)),
        (wp(command=22, param1=15.7), wp(command=22, param1=15.0)),  # take-off pitch in p1
        (
            replace(wp(command=20), altitude_m=0.0),
            MissionItem(seq=1, frame=0, command=20),  # RTL: nothing kept at all
        ),
        (  # DO_LAND_START has a location, and keeps it
            wp(command=189, param1=3.0),
            wp(command=189),
        ),
    ],
)
def test_items_read_back_as_arduplane_stores_them(
    sent: MissionItem, read_back: MissionItem
) -> None:
    assert storage.check_mission_item(sent) == MissionResult.ACCEPTED
    assert storage.stored_mission_item(sent) == read_back


def test_fence_items_read_back_with_autocontinue_frame_and_z_zero() -> None:
    circle = MissionItem(seq=0, frame=3, command=5004, param1=500.0004, param2=7.0,
                         latitude_deg=47.41, longitude_deg=8.58, altitude_m=123.0)  # fmt: skip
    vertex = replace(circle, seq=1, command=5001, param1=3.0)
    assert storage.stored_fence_item(circle) == MissionItem(  # ArduPlane 4.7: float32 radius
        seq=0, frame=0, command=5004, param1=f32(500.0004), latitude_deg=47.41,
        longitude_deg=8.58, autocontinue=False,
    )  # fmt: skip
    assert storage.stored_fence_item(replace(circle, param1=150.7)).param1 == f32(150.7)
    stored_vertex = storage.stored_fence_item(vertex)
    assert (stored_vertex.param1, stored_vertex.frame, stored_vertex.autocontinue) == (3, 0, False)
    assert storage.check_fence_item(replace(circle, frame=2)) == MissionResult.UNSUPPORTED_FRAME


def test_a_fence_arduplane_would_not_write_is_refused_whole_with_error() -> None:
    server = served()
    circle = MissionItem(seq=0, frame=0, command=5004, param1=500.0, latitude_deg=47.41,
                         longitude_deg=8.58)  # fmt: skip
    assert upload(server, [circle], mission_type=1)[-1][0].result == MissionResult.ACCEPTED
    kept = server.fence
    bad = [
        [replace(circle, param1=0.0)],  # "Non-positive circle radius"
        [
            replace(circle, command=5001, param1=2.0),
            replace(circle, seq=1, command=5001, param1=2.0),
        ],
        [replace(circle, command=5001, param1=3.0), replace(circle, seq=1, command=5004)],
    ]
    for fence in bad:
        assert upload(server, fence, mission_type=1)[-1][0].result == MissionResult.ERROR
        assert server.fence == kept


def test_before_mission_init_an_upload_gets_no_space_and_seq_0_is_a_zeroed_home() -> None:
    server = VehicleMissions(home=None, ready=False)
    replies = server.handle(MissionCount(count=3), A, 0.0)
    assert replies == [
        (MissionAck(result=MissionResult.NO_SPACE), A),
        (StatusText(severity=4, text="Only 0 items are supported"), (0, 0)),
    ]
    item = server.handle(MissionRequest(seq=0), A, 0.0)[0][0]
    assert isinstance(item, MissionItemMessage)
    assert (item.item.command, item.item.latitude_deg, item.item.altitude_m) == (16, 0.0, 0.0)
    server.ready = True
    server.set_home(HOME)
    elsewhere = waypoint(0, lat=1.0)
    assert upload(server, [elsewhere, waypoint(1)])[-1][0].result == MissionResult.ACCEPTED
    assert server.mission[0] == HOME  # the vehicle's own home, not what was uploaded
    server.running = True  # AP_Mission::clear() refuses while the mission runs
    assert server.handle(MissionClearAll(), A, 0.0) == [(MissionAck(result=MissionResult.ERROR), A)]


@pytest.mark.parametrize(
    ("speed", "honoured"),
    [(9.0, True), (22.0, True), (22.01, False), (8.99, False), (-2.0, True), (0.0, False)],
)
def test_do_change_speed_is_honoured_within_the_airspeed_limits_inclusive(
    speed: float, honoured: bool
) -> None:
    limits = {"AIRSPEED_MIN": 9.0, "AIRSPEED_MAX": 22.0}
    item = MissionItem(seq=2, frame=2, command=178, param1=0.0, param2=speed, param3=-1.0)
    assert arduplane.speed_change_honoured(item, limits) is honoured
    ground_speed = replace(item, param1=1.0)
    assert arduplane.speed_change_honoured(ground_speed, limits) is False


def test_the_speeds_arduplane_flies() -> None:
    params = {"AIRSPEED_MIN": 9.0, "AIRSPEED_MAX": 40.0, "AIRSPEED_CRUISE": 30.0}
    assert arduplane.target_airspeed_eas(36.789, params) == 36.78  # whole cm/s
    assert arduplane.target_airspeed_eas(45.0, params) == 40.0  # limited to AIRSPEED_MAX
    items = [HOME, MissionItem(seq=1, frame=2, command=178, param2=50.0),
             MissionItem(seq=2, frame=2, command=178, param2=-2.0)]  # fmt: skip
    flown = arduplane.mission_for_flight(items, params)
    assert [i.seq for i in flown] == [0, 1, 2]
    assert flown[1].param1 == arduplane.NOT_AN_AIRSPEED  # above AIRSPEED_MAX: not flown
    assert (flown[2].param1, flown[2].param2) == (0.0, 30.0)  # -2: AIRSPEED_CRUISE again


def raw_items(items: list[MissionItem], mission_type: int = 0) -> list:  # type: ignore[type-arg]
    os.environ["MAVLINK20"] = "1"
    from pymavlink.dialects.v20 import ardupilotmega as dialect

    return [
        dialect.MAVLink_mission_item_int_message(
            1,
            1,
            it.seq,
            it.frame,
            it.command,
            0,
            int(it.autocontinue),
            it.param1,
            it.param2,
            it.param3,
            it.param4,
            round(it.latitude_deg * (1 if it.frame == 2 else 1e7)),
            round(it.longitude_deg * (1 if it.frame == 2 else 1e7)),
            it.altitude_m,
            mission_type,
        )
        for it in items
    ]


def upload_raw(conn, items: list[MissionItem], mission_type: int = 0) -> int:  # type: ignore[no-untyped-def]
    """A plain MAVLink upload; the MISSION_ACK's result."""
    messages = raw_items(items, mission_type)
    conn.mav.mission_count_send(1, 1, len(items), mission_type)
    while True:
        msg = recv(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"])
        if msg.get_type() == "MISSION_ACK":
            return int(msg.type)
        conn.mav.send(messages[msg.seq])


def download_raw(conn, mission_type: int = 0) -> list:  # type: ignore[no-untyped-def,type-arg]
    conn.mav.mission_request_list_send(1, 1, mission_type)
    count = recv(conn, "MISSION_COUNT").count
    items = []
    for seq in range(count):
        conn.mav.mission_request_int_send(1, 1, seq, mission_type)
        items.append(recv(conn, "MISSION_ITEM_INT", seq=seq))
    return items


@pytest.mark.slow
def test_booting_it_refuses_uploads_then_reads_them_back_as_arduplane_stores_them(
    start_sitl,
) -> None:  # type: ignore[no-untyped-def]
    vehicle = start_sitl(None, "--speedup", "1", "--boot-s", "5", listen=True, ready="link up:")
    conn = gcs(vehicle.port)
    beat = recv(conn, "HEARTBEAT", type=1)
    assert (beat.custom_mode, beat.system_status) == (16, 2)  # INITIALISING, CALIBRATING
    conn.mav.mission_count_send(1, 1, 3, 0)
    assert recv(conn, "MISSION_ACK").type == MissionResult.NO_SPACE
    recv(conn, "STATUSTEXT", text="Only 0 items are supported")
    conn.mav.mission_request_int_send(1, 1, 0, 0)
    home = recv(conn, "MISSION_ITEM_INT", seq=0)
    assert (home.x, home.y, home.z) == (0, 0, 0)  # no home yet
    assert command(conn, 400, 1) == 4  # and no arming
    beat = recv(conn, "HEARTBEAT", timeout_s=20, type=1, system_status=3)  # STANDBY
    assert beat.custom_mode == 0  # MANUAL (INITIAL_MODE)
    vehicle.wait_for("ready:")
    sent = [
        waypoint(0, lat=1.0),  # not home: the vehicle keeps its own
        replace(waypoint(1, command=22, param1=15.0), altitude_m=500.0),
        MissionItem(
            seq=2,
            frame=2,
            command=178,
            param2=41.7,
            param3=-1.0,
            latitude_deg=3.0,
            longitude_deg=4.0,
            altitude_m=5.0,
        ),
        waypoint(3, frame=6, param1=5.0, param2=300.0, altitude_m=123.456),
        waypoint(4, command=17, param3=-429.7, altitude_m=-1.999),
    ]
    assert upload_raw(conn, sent) == MissionResult.ACCEPTED
    back = download_raw(conn)
    assert (back[0].x, back[0].y, back[0].z) == (473977420, 85455940, 497.5)  # its home
    speed = back[2]
    assert (speed.frame, speed.x, speed.y, speed.z) == (0, 0, 0, 0.0)
    assert speed.param2 == pytest.approx(41.7, abs=1e-5) and speed.autocontinue == 1
    point = back[3]
    assert (point.frame, point.param1, point.param2) == (3, 0.0, 255.0)
    assert point.z == pytest.approx(123.45, abs=1e-5)  # truncated to whole centimetres
    assert (back[4].param3, back[4].z) == (-429.0, pytest.approx(-1.99, abs=1e-5))
    fence = [
        MissionItem(
            seq=0,
            frame=3,
            command=5004,
            param1=500.0,
            latitude_deg=47.41,
            longitude_deg=8.58,
            altitude_m=123.0,
        ),
        *(
            MissionItem(
                seq=1 + i,
                frame=6,
                command=5001,
                param1=3.0,
                latitude_deg=47.39 + i * 0.01,
                longitude_deg=8.5 + (i % 2) * 0.02,
                altitude_m=50.0,
            )
            for i in range(3)
        ),
    ]
    assert upload_raw(conn, fence, mission_type=1) == MissionResult.ACCEPTED
    fenced = download_raw(conn, 1)
    assert [(f.frame, f.autocontinue, f.z) for f in fenced] == [(0, 0, 0.0)] * 4
    assert [f.param1 for f in fenced] == [500.0, 3.0, 3.0, 3.0]
    conn.close()
    assert vehicle.stop() == 0


def _measure_speed(conn, first: int, last: int) -> tuple[float, float, list[str]]:  # type: ignore[no-untyped-def]
    """Median true airspeed (VFR_HUD) and altitude between MISSION_ITEM_REACHED `first` and
    `last`, and the status texts seen since the start."""
    texts: list[str] = []
    speeds: list[float] = []
    altitudes: list[float] = []
    inside = False
    deadline = time.monotonic() + 300  # 600 s of flight: 12 s at 50x, more when loaded
    while time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.5)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            texts.append(msg.text)
        elif kind == "MISSION_ITEM_REACHED":
            inside = inside or msg.seq == first
            if msg.seq == last:
                break
        elif inside and kind == "VFR_HUD":
            speeds.append(msg.airspeed)
        elif inside and kind == "GLOBAL_POSITION_INT":
            altitudes.append(msg.alt / 1000.0)
    assert speeds and altitudes, texts
    return float(np.median(speeds)), float(np.median(altitudes)), texts


@pytest.mark.slow
def test_do_change_speed_above_airspeed_max_is_ignored_and_within_is_flown_as_eas(
    start_sitl,
) -> None:  # type: ignore[no-untyped-def]
    from flightsim.settings import SimulationSpec
    from flightsim.validate import validate

    scenario = load_scenario(SCENARIO)
    cruise_eas = arduplane.scenario_params(scenario, SimulationSpec(aircraft="c172p"))[
        "AIRSPEED_CRUISE"
    ]
    base = build_mission_from(scenario, paper_zigzag_m(scenario)).items
    vehicle = start_sitl(None, "--param", "AIRSPEED_MAX=40", listen=True)
    conn = gcs(vehicle.port)

    def fly(speed: float) -> tuple[float, float, list[str]]:
        items = [replace(i, param2=speed) if i.command == 178 else i for i in base]
        assert upload_raw(conn, items) == MissionResult.ACCEPTED
        command(conn, 400, 1)
        assert command(conn, 300) == 0  # MISSION_START: a new flight from the start
        return _measure_speed(conn, 5, 7)

    tas, altitude, texts = fly(45.0)  # above AIRSPEED_MAX: ignored, silently
    assert not any(t.startswith("Set airspeed") for t in texts), texts
    expected = tas_from_eas(min(cruise_eas, 40.0), altitude)  # AIRSPEED_CRUISE, limited
    assert tas == pytest.approx(expected, rel=0.05)
    assert abs(tas - tas_from_eas(45.0, altitude)) > 0.1 * tas
    tas, altitude, texts = fly(33.0)  # within AIRSPEED_MIN..MAX: taken, as EAS
    assert "Set airspeed 33 m/s" in texts
    # Flown as validation's model flies a DO_CHANGE_SPEED of 33 m/s (its log's airspeed
    # between the same items, on the vehicle's own parameters).
    items = tuple(replace(i, param2=33.0) if i.command == 178 else i for i in base)
    mission = build_mission_from(scenario, paper_zigzag_m(scenario))
    log = validate(replace(mission, items=items), scenario, SimulationSpec(aircraft="c172p")).log
    at = {seq: e.time_s for e in log.events for seq in e.seqs}
    legs = (log.time_s >= at[5]) & (log.time_s <= at[7])
    assert tas == pytest.approx(float(np.median(log.airspeed_m_s[legs])), rel=0.02)
    assert altitude == pytest.approx(float(np.median(log.altitude_m[legs])), abs=20.0)
    conn.close()
    assert vehicle.stop() == 0


@pytest.mark.slow
def test_time_boot_ms_and_telemetry_run_on_simulated_time(start_sitl) -> None:  # type: ignore[no-untyped-def]
    vehicle = start_sitl(None, "--speedup", "10", listen=True)
    conn = gcs(vehicle.port)
    recv(conn, "GLOBAL_POSITION_INT")
    stamps: list[int] = []
    heartbeats = 0
    wall0 = time.monotonic()
    while time.monotonic() - wall0 < 3.0:
        msg = conn.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT"], blocking=True, timeout=0.5)
        if msg is None:
            continue
        if msg.get_type() == "GLOBAL_POSITION_INT":
            stamps.append(msg.time_boot_ms)
        elif msg.type == 1:
            heartbeats += 1
    wall = time.monotonic() - wall0
    sim = (stamps[-1] - stamps[0]) / 1000.0
    assert stamps == sorted(stamps)
    # 10 Hz and 1 Hz of simulated time: ten times as many per wall second at 10x (on
    # wall-clock time it would be a tenth of that; a loaded CI machine drops a few).
    assert len(stamps) == pytest.approx(10.0 * sim, rel=0.25)
    assert heartbeats == pytest.approx(sim, abs=2.0)
    assert 5.0 < sim / wall < 10.5  # simulated seconds per wall second (1 on wall time)
    conn.close()
    assert vehicle.stop() == 0


def test_sitl_refuses_unknown_parameters_before_it_starts(
    tmp_path: Path, monkeypatch, capsys
) -> None:  # type: ignore[no-untyped-def]
    base = ("sitl", "--scenario", str(SCENARIO), "--connect", f"udpout:{LOCALHOST}:9")
    assert uavplan(monkeypatch, *base, "--param", "ARSPD_FBW_MAX=30") == 2
    assert "ArduPlane has no parameter ARSPD_FBW_MAX" in capsys.readouterr().err
    assert uavplan(monkeypatch, *base, "--param", "AIRSPEED_MAX") == 2
    assert "expected NAME=VALUE" in capsys.readouterr().err
    params = tmp_path / "vehicle.param"
    params.write_text("AIRSPEED_MAX,30\nLIM_ROLL_CD,4500\n")
    assert uavplan(monkeypatch, *base, "--params", str(params)) == 2
    assert "no parameter LIM_ROLL_CD" in capsys.readouterr().err
