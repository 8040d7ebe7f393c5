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

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightsim.sitl.missions import VehicleMissions
from mission_planner import cli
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
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import read_mission, write_mission
from mission_planner.mission.model import MissionItem, home_item
from mission_planner.planning.scenario import load_scenario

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
    ) -> None:
        self.port = free_udp_port() if connect is not None else 14550
        here, there = ("udpout", "udpin") if listen else ("udpin", "udpout")
        self.url = f"{here}:{LOCALHOST}:{self.port}"  # the ground station's side
        if connect == "":
            connect = f"{there}:{LOCALHOST}:{self.port}"
        super().__init__(SCENARIO, connect, *extra, speedup=SPEEDUP, out=out)


@pytest.fixture
def start_sitl() -> Iterator[type[Sitl]]:
    started: list[Sitl] = []

    def start(
        out: Path | None = None, *extra: str, listen: bool = False, connect: str | None = ""
    ) -> Sitl:
        vehicle = Sitl(out, *extra, listen=listen, connect=connect)
        started.append(vehicle)
        return vehicle

    yield start  # type: ignore[misc]
    for vehicle in started:
        if vehicle.proc.poll() is None:
            vehicle.stop()


def uavplan(monkeypatch: pytest.MonkeyPatch, *argv: str) -> int:
    if "transfer" not in cli.COMMAND_MODULES:
        monkeypatch.setattr(cli, "COMMAND_MODULES", (*cli.COMMAND_MODULES, "transfer"))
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


def recv(conn, kind: str, timeout_s: float = 10.0, **match):  # type: ignore[no-untyped-def]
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


def upload(server: VehicleMissions, items: list[MissionItem], sender=A) -> list:  # type: ignore[no-untyped-def]
    replies = server.handle(MissionCount(count=len(items)), sender, 0.0)
    for item in items:
        replies += server.handle(MissionItemMessage(item=item), sender, 0.0)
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
        (
            waypoint(1, frame=4, command=178),
            MissionResult.UNSUPPORTED_FRAME,
        ),  # DO_ in a local frame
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
        (MissionAck(result=MissionResult.NO_SPACE), A)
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


@pytest.mark.slow
def test_mavsdk_flies_the_paper_mission_to_completion(
    start_sitl, paper_files: tuple[Path, Path], tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    import mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission_raw import MissionItem as RawItem
    from mavsdk.plugins.mission_raw import MissionRaw
    from mavsdk.plugins.telemetry import Telemetry

    out = tmp_path / "flown"
    vehicle = start_sitl(out)
    mission = read_mission(paper_files[0])
    items = [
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
        deadline = time.monotonic() + 60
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
        assert min(p.absolute_altitude_m for p in track) > 1300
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
        expect("Saved 11 waypoints")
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
    # What MAVProxy saved from its `wp list` is the file it loaded (to its 6 decimals).
    saved = tmp_path / "listed.waypoints"
    saved.write_text((tmp_path / "way.txt").read_text())
    original = read_mission(waypoints)
    assert same_mission(read_mission(saved).items, original.items, deg_tol=1e-6)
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
    assert uavplan(monkeypatch, "download", "--connect", vehicle.url, "--out", str(back)) == 0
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
    # The flight takes 13 s at 10x: time to look. Two stations (pymavlink and uavplan).
    vehicle = start_sitl(out, "--speedup", "10", listen=True)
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
    assert (armed.base_mode & 128, armed.system_status) == (128, 4)
    assert command(conn, 300) == 0  # MISSION_START
    reached = recv(conn, "MISSION_ITEM_REACHED", timeout_s=20, seq=4)
    assert reached is not None
    assert recv(conn, "HEARTBEAT", type=1).custom_mode == 10
    assert command(conn, 400, 0) == 4  # no disarming in the air
    assert command(conn, 176, 1, 12) == 0  # LOITER pauses the mission
    assert recv(conn, "MISSION_CURRENT", mission_state=4).total == 11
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
    both at the altitude held; AUTO resumes and the mission completes."""
    from flightsim.settings import SimulationSpec
    from flightsim.sitl import PlaneMode, SitlOptions, SitlVehicle
    from mission_planner.link.mavlink import Command, Received

    scenario = load_scenario(SCENARIO)
    mission = build_mission_from(scenario, paper_zigzag_m(scenario))
    options = SitlOptions(speedup=20.0, out_dir=tmp_path)
    vehicle = SitlVehicle(scenario, SimulationSpec(), options, say=lambda _text: None)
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
    fly(300, until=lambda: vehicle.reached_seq >= 5)
    assert vehicle.reached_seq == 5
    for custom, centre in ((PlaneMode.LOITER, None), (PlaneMode.RTL, (0.0, 0.0))):
        assert mode(custom) == 0
        orbit = vehicle._orbit.orbit if vehicle._orbit is not None else None
        assert orbit is not None
        if centre is not None:
            assert (orbit.x_m, orbit.y_m) == centre
        assert vehicle._mission_current().mission_state == 4  # MISSION_STATE_PAUSED
        last = fly(400)[-60:]
        radii = [math.hypot(x - orbit.x_m, y - orbit.y_m) for x, y, _ in last]
        assert all(abs(r - orbit.radius_m) < 15.0 for r in radii)
        assert all(abs(z - orbit.altitude_m) < 5.0 for _, _, z in last)
    assert mode(PlaneMode.AUTO) == 0
    fly(900, until=lambda: vehicle._mission_done)
    assert vehicle.flight is not None and vehicle.flight.completed
    assert vehicle.reached_seq == len(mission.items) - 1
    report = json.loads((tmp_path / "validation.json").read_text())
    assert report["completed"] and report["waypoints_reached"] == 8
