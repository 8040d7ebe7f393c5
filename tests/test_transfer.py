"""Mission upload, download, clear and verify over MAVLink, against real peers on 127.0.0.1:
MAVSDK as an autopilot, our pymavlink vehicle (error ACKs, signing), a seeded lossy relay."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission_planner import cli
from mission_planner.errors import UserError
from mission_planner.link.mavlink import (
    LinkError,
    MavlinkLink,
    MissionAck,
    MissionCount,
    MissionItemMessage,
    MissionType,
    NoHeartbeat,
    RecordingLink,
    item_fields,
    mission_result_name,
    over_the_wire,
    parse_url,
    signing_key,
)
from mission_planner.link.transfer import (
    MAV_MISSION_NO_SPACE,
    MissionRefused,
    MissionServer,
    ProtocolViolation,
    Timing,
    TransferError,
    TransferTimeout,
    VerifyMismatch,
    compare_items,
    download_items,
    download_mission,
    fence_circles,
    fence_items,
    upload_mission,
)
from mission_planner.mission.model import (
    FenceCircle,
    Firmware,
    HomePosition,
    Mission,
    MissionItem,
    home_item,
)

from peers import LossyRelay, MavsdkAutopilot, PymavlinkVehicle

HOME = HomePosition(latitude_deg=47.397742, longitude_deg=8.545594, altitude_m=497.5)
METRES_PER_UNIT = 50.0
# For a 127.0.0.1 round trip (well under 1 ms) QGC's 1.5 s / 0.25 s only make the tests
# slow; the ratio and the retry counts stay. MAVSDK's own re-request interval is shortened
# to match (`Mavsdk::set_timeout_s`).
FAST = Timing(timeout_s=0.15, item_timeout_s=0.05, retries=5, attempts=3)
MAVSDK_TIMEOUT_S = 0.05


def _latlon(x_units: float, y_units: float) -> tuple[float, float]:
    north_m, east_m = y_units * METRES_PER_UNIT, x_units * METRES_PER_UNIT
    lat = HOME.latitude_deg + north_m / 111_320.0
    lon = HOME.longitude_deg + east_m / (111_320.0 * math.cos(math.radians(HOME.latitude_deg)))
    return lat, lon


def paper_mission(*, firmware: Firmware = Firmware.ARDUPILOT) -> Mission:
    """Like the paper run: home, takeoff, cruise speed, start, 14 waypoints, goal, RTL
    (20 items), with the paper's six threats as exclusion circles."""
    items: list[MissionItem] = [home_item(HOME)]
    lat0, lon0 = _latlon(0, 0)
    items.append(
        MissionItem(seq=1, frame=3, command=22, param1=12.0, latitude_deg=lat0,
                    longitude_deg=lon0, altitude_m=120.0)
    )  # fmt: skip
    items.append(MissionItem(seq=2, frame=2, command=178, param1=0, param2=45.0, param3=-1))
    for k in range(16):
        t = k / 15
        lat, lon = _latlon(65 * t + 9 * math.sin(3 * t), 100 * t)
        items.append(
            MissionItem(seq=len(items), frame=0, command=16, param2=37.5 + k,
                        latitude_deg=lat, longitude_deg=lon,
                        altitude_m=1500.0 + 123.456 * math.sin(k))
        )  # fmt: skip
    items.append(MissionItem(seq=len(items), frame=2, command=20))
    threats = [((15, 24), 9), ((38, 50), 12), ((49, 74), 9), ((20, 62), 8), ((59, 88), 6),
               ((52, 28), 10)]  # fmt: skip
    fence = tuple(
        FenceCircle(
            latitude_deg=_latlon(*c)[0],
            longitude_deg=_latlon(*c)[1],
            radius_m=r * METRES_PER_UNIT,
        )
        for c, r in threats
    )
    mission = Mission(
        items=tuple(items), planned_home=HOME, firmware=Firmware.ARDUPILOT, fence_circles=fence
    )
    return mission.with_firmware(firmware)


def uavplan(monkeypatch: pytest.MonkeyPatch, *argv: str) -> int:
    """The real `uavplan` entry point, with `transfer` (and `inspect`) registered until the
    lead adds them to COMMAND_MODULES."""
    wanted = tuple(name for name in ("transfer", "inspect") if name not in cli.COMMAND_MODULES)
    if wanted:
        monkeypatch.setattr(cli, "COMMAND_MODULES", (*cli.COMMAND_MODULES, *wanted))
    return cli.main(list(argv))


FAST_FLAGS = ("--timeout", "0.15", "--retries", "5")


# ---------------------------------------------------------------------------------------
# Encoding, URLs, keys, comparison: no peer needed.

global_items = st.builds(
    MissionItem,
    seq=st.integers(0, 65535),
    frame=st.sampled_from([0, 3, 5, 6, 10, 11]),
    command=st.integers(0, 65535),
    param1=st.floats(-1000, 1000),
    param2=st.floats(-1000, 1000),
    param3=st.floats(-1000, 1000),
    param4=st.floats(-360, 360),
    latitude_deg=st.floats(-90, 90),
    longitude_deg=st.floats(-180, 180),
    altitude_m=st.floats(-500, 10_000),
    autocontinue=st.booleans(),
)


@given(global_items)
def test_an_item_survives_mission_item_int_within_verify_tolerances(item: MissionItem) -> None:
    wire = over_the_wire(item)
    assert wire.same_as(item)
    assert over_the_wire(wire) == wire  # what a vehicle stores encodes to itself


@pytest.mark.parametrize(
    ("frame", "latitude_deg", "x"),
    [
        (0, 47.3977419, 473977419),  # degrees * 1e7
        (3, -33.8688197, -338688197),
        (2, 7.0, 7),  # MAV_FRAME_MISSION: a plain integer (e.g. a DO_JUMP target)
        (0, math.nan, 0),  # unused position
    ],
)
def test_item_positions_are_scaled_by_frame(frame: int, latitude_deg: float, x: int) -> None:
    item = MissionItem(seq=0, frame=frame, command=16, latitude_deg=latitude_deg)
    assert item_fields(item)["x"] == x


def test_an_item_the_message_cannot_carry_is_refused() -> None:
    with pytest.raises(ValueError, match="latitude_deg"):
        item_fields(MissionItem(seq=0, frame=2, command=177, latitude_deg=3e9))


@pytest.mark.parametrize(
    ("url", "text"),
    [
        ("udpin:0.0.0.0:14550", "udpin:0.0.0.0:14550"),
        ("udp::14550", "udpin:0.0.0.0:14550"),
        ("udpout:127.0.0.1:14540", "udpout:127.0.0.1:14540"),
        ("tcp:127.0.0.1:5760", "tcp:127.0.0.1:5760"),
        ("/dev/ttyUSB0,921600", "/dev/ttyUSB0,921600"),
        ("/dev/ttyACM0", "/dev/ttyACM0,57600"),
    ],
)
def test_connection_urls(url: str, text: str) -> None:
    assert str(parse_url(url)) == text


@pytest.mark.parametrize("url", ["udpout::14550", "udp:host", "tcp:1.2.3.4:99999", "flight.tlog"])
def test_bad_connection_urls_are_bad_input(url: str) -> None:
    with pytest.raises(LinkError, match="--connect") as caught:
        parse_url(url)
    assert caught.value.exit_code == 2


def test_signing_keys() -> None:
    assert signing_key("ab" * 32) == bytes([0xAB] * 32)
    assert signing_key("correct horse") == hashlib.sha256(b"correct horse").digest()


def test_result_names() -> None:
    assert mission_result_name(0) == "MAV_MISSION_ACCEPTED"
    assert mission_result_name(MAV_MISSION_NO_SPACE) == "MAV_MISSION_NO_SPACE"


def test_compare_skips_only_ardupilot_home() -> None:
    sent = paper_mission().items
    vehicle_home = MissionItem(seq=0, frame=0, command=16, latitude_deg=1.0, altitude_m=9.0)
    got = (vehicle_home, *sent[1:])
    assert compare_items(sent, got, vehicle_home_at_0=True) == []
    assert compare_items(sent, got, vehicle_home_at_0=False)[0].startswith("item 0: ")
    moved = list(sent)
    moved[5] = replace(sent[5], altitude_m=sent[5].altitude_m + 0.02)
    assert compare_items(sent, moved, vehicle_home_at_0=True) == [
        f"item 5: altitude_m {over_the_wire(sent[5]).altitude_m!r} != {moved[5].altitude_m!r}"
    ]
    assert (
        "holds 19 items, 20 were uploaded"
        in compare_items(sent, sent[:-1], vehicle_home_at_0=True)[0]
    )


def test_the_vehicle_side_commits_only_a_complete_upload() -> None:
    server = MissionServer(timing=Timing(item_timeout_s=0.01, retries=1))
    first = MissionItem(seq=0, frame=0, command=16)
    assert server.handle(MissionCount(count=2), now=0.0)[0].seq == 0  # type: ignore[union-attr]
    server.handle(MissionItemMessage(item=first), now=0.0)
    assert server.poll(now=1.0)  # re-request
    abandoned = server.poll(now=2.0)
    assert abandoned[0].result == 15  # type: ignore[union-attr]  # OPERATION_CANCELLED
    assert server.lists[MissionType.MISSION] == ()


# ---------------------------------------------------------------------------------------
# MAVSDK as the autopilot.


@pytest.fixture
def autopilot() -> Iterator[MavsdkAutopilot]:
    with MavsdkAutopilot(timeout_s=MAVSDK_TIMEOUT_S) as peer:
        yield peer


@pytest.mark.slow
def test_mavsdk_receives_exactly_the_paper_mission(autopilot: MavsdkAutopilot) -> None:
    mission = paper_mission()
    with MavlinkLink(autopilot.url) as link:
        link.wait_heartbeat(5.0)
        report = upload_mission(link, mission, timing=FAST)
    assert report.verified
    assert report.fence == "verified"
    [(result, kind, received), (fence_result, fence_kind, fence)] = autopilot.wait_uploads(2)
    assert (result, kind, fence_result, fence_kind) == ("SUCCESS", 0, "SUCCESS", 1)
    assert [f.param1 for f in fence] == [c.radius_m for c in mission.fence_circles]
    assert len(received) == len(mission.items) == 20
    for sent, got in zip(mission.items, received, strict=True):
        assert over_the_wire(sent) == got  # MAVSDK's own decoding of our MISSION_ITEM_INT
        assert sent.same_as(got)


@pytest.mark.slow
def test_download_writes_a_file_that_reads_back_identically(
    autopilot: MavsdkAutopilot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from mission_planner.mission.formats import read_mission, write_mission

    mission = paper_mission()
    source = write_mission(mission, tmp_path / "paper.plan")
    assert uavplan(monkeypatch, "upload", str(source), "--connect", autopilot.url,
                   *FAST_FLAGS) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "uploaded 20 mission items, verified" in out
    # What the vehicle holds is the mission as MISSION_ITEM_INT carries it.
    held = replace(
        mission,
        items=tuple(over_the_wire(item) for item in mission.items),
        fence_circles=fence_circles(
            [over_the_wire(item) for item in fence_items(mission.fence_circles)]
        ),
    )
    for name in ("down.plan", "down.waypoints"):
        target = tmp_path / name
        assert uavplan(monkeypatch, "download", "--connect", autopilot.url, "--out",
                       str(target), *FAST_FLAGS) == 0  # fmt: skip
        assert "wrote 20 mission items" in capsys.readouterr().out
        back = read_mission(target)
        if name.endswith(".plan"):
            assert back.items == held.items
            assert back.fence_circles == held.fence_circles
        else:  # QGC WPL 110 keeps 6 decimals of altitude: well inside 1 cm
            assert all(a.same_as(b) for a, b in zip(held.items, back.items, strict=True))
    # `uavplan inspect` prints the same table for the download as for the held mission.
    expected = write_mission(held, tmp_path / "held.plan")
    assert uavplan(monkeypatch, "inspect", str(expected)) == 0
    before = capsys.readouterr().out
    assert uavplan(monkeypatch, "inspect", str(tmp_path / "down.plan")) == 0
    after = capsys.readouterr().out
    assert _table(before) == _table(after) and len(_table(after)) >= 20


def _table(text: str) -> list[str]:
    # The table rows, without the header line that names the file.
    return [line for line in text.splitlines() if line[:1].isdigit()]


@pytest.mark.slow
def test_px4_numbering_and_clear(
    autopilot: MavsdkAutopilot, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    mission = paper_mission(firmware=Firmware.PX4)
    assert len(mission.items) == 19  # no home item
    with MavlinkLink(autopilot.url) as link:
        link.wait_heartbeat(5.0)
        upload_mission(link, mission, timing=FAST)
        back = download_mission(link, firmware=Firmware.PX4, timing=FAST)
        assert [i.command for i in back.items] == [i.command for i in mission.items]
    assert uavplan(monkeypatch, "clear", "--connect", autopilot.url, *FAST_FLAGS) == 0
    assert "clearing its mission, geofence, rally points" in capsys.readouterr().out
    with MavlinkLink(autopilot.url) as link:
        link.wait_heartbeat(5.0)
        assert download_items(link, timing=FAST) == ()
        assert download_items(link, mission_type=MissionType.FENCE, timing=FAST) == ()


@pytest.mark.slow
def test_target_system_picks_the_vehicle(autopilot: MavsdkAutopilot) -> None:
    with MavlinkLink(autopilot.url) as link:
        assert link.wait_heartbeat(5.0, system_id=1).system_id == 1
        with pytest.raises(NoHeartbeat, match="no heartbeat from system 42"):
            link.wait_heartbeat(1.5, system_id=42)


# ---------------------------------------------------------------------------------------
# Loss.


@pytest.mark.slow
def test_fifty_uploads_through_twenty_percent_loss_each_way_all_verify() -> None:
    # The mission alone (the geofence path is covered above), 50 times over one link.
    mission = replace(paper_mission(), fence_circles=())
    # Per attempt, about one upload in five loses its final MISSION_ACK (vehicles do not
    # resend it), and MAVSDK abandons about one transfer in eight after five tries at an
    # item: restarts are the protocol's only remedy, so this link is given more of them
    # than the default (the most one upload needed in trial runs was 7).
    lossy = Timing(timeout_s=0.1, item_timeout_s=0.03, retries=5, attempts=20)
    attempts: list[int] = []
    with (
        MavsdkAutopilot(timeout_s=0.03) as autopilot,
        LossyRelay(autopilot.port, seed=20240611, drop=0.2, duplicate=0.05, reorder=0.05) as relay,
        MavlinkLink(relay.url) as link,
    ):
        link.wait_heartbeat(5.0)
        for _ in range(50):
            report = upload_mission(link, mission, timing=lossy)
            assert report.verified
            attempts.append(report.attempts)
        result, kind, last = autopilot.uploads[-1]
        assert (result, kind) == ("SUCCESS", 0)
        assert [over_the_wire(a) for a in mission.items] == list(last)
        for direction in (relay.up.stats, relay.down.stats):
            total = direction.forwarded - direction.duplicated + direction.dropped
            assert 0.15 < direction.dropped / total < 0.25
            assert direction.duplicated > 0 and direction.reordered > 0
    print(f"50 uploads: {sum(attempts)} attempts, at most {max(attempts)} for one; "
          f"relay up {relay.up.stats}, down {relay.down.stats}")  # fmt: skip


@pytest.mark.slow
def test_total_loss_before_the_heartbeat_fails_with_exit_1(
    autopilot: MavsdkAutopilot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    with LossyRelay(autopilot.port, seed=1, drop=1.0) as relay:
        code = uavplan(monkeypatch, "upload", str(source), "--connect", relay.url,
                       "--timeout", "0.1", "--retries", "2")  # fmt: skip
    captured = capsys.readouterr()
    assert code == 1
    assert captured.out == ""
    assert "no heartbeat from a vehicle" in captured.err and "within 3 s" in captured.err
    assert autopilot.uploads == []


@pytest.mark.slow
def test_total_loss_mid_session_gives_up_after_the_documented_budget(
    autopilot: MavsdkAutopilot,
) -> None:
    timing = Timing(timeout_s=0.1, item_timeout_s=0.02, retries=2, attempts=2)
    with (
        LossyRelay(autopilot.port, seed=2, drop=0.0, duplicate=0.0, reorder=0.0) as relay,
        MavlinkLink(relay.url) as mavlink,
    ):
        mavlink.wait_heartbeat(5.0)
        relay.drop = 1.0
        link = RecordingLink(inner=mavlink)
        with pytest.raises(TransferTimeout) as caught:
            upload_mission(link, paper_mission(), timing=timing)
    message = str(caught.value)
    assert "did not answer MISSION_COUNT" in message and "gave up after 2 attempts" in message
    assert caught.value.exit_code == 1
    # The budget is structural: (retries + 1) counts per attempt, attempts restarts.
    counts = [m for m in link.sent if isinstance(m, MissionCount)]
    assert len(counts) == timing.attempts * (timing.retries + 1)
    assert not any(result == "SUCCESS" for result, _, _ in autopilot.uploads)


# ---------------------------------------------------------------------------------------
# Our pymavlink vehicle: error ACKs and signing.


@pytest.mark.slow
def test_an_error_ack_is_named_and_exits_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.waypoints")
    with PymavlinkVehicle(refuse={MissionType.MISSION: MAV_MISSION_NO_SPACE}) as vehicle:
        with MavlinkLink(vehicle.url) as link:
            link.wait_heartbeat(5.0)
            with pytest.raises(MissionRefused) as caught:
                upload_mission(link, paper_mission(), timing=FAST)
        assert caught.value.result_name == "MAV_MISSION_NO_SPACE"
        code = uavplan(monkeypatch, "upload", str(source), "--connect", vehicle.url, *FAST_FLAGS)
    captured = capsys.readouterr()
    assert code == 1 and captured.out == ""
    assert "MAV_MISSION_NO_SPACE" in captured.err and "refused the mission upload" in captured.err
    assert vehicle.server.lists[MissionType.MISSION] == ()


@pytest.mark.slow
def test_a_vehicle_without_geofence_support_still_takes_the_mission() -> None:
    with (
        PymavlinkVehicle(refuse={MissionType.FENCE: 3}) as vehicle,
        MavlinkLink(vehicle.url) as link,
    ):
        link.wait_heartbeat(5.0)
        report = upload_mission(link, paper_mission(), timing=FAST)
    assert report.verified and "MAV_MISSION_UNSUPPORTED" in report.fence
    assert len(vehicle.server.lists[MissionType.MISSION]) == 20


@pytest.mark.slow
def test_a_refused_geofence_fails_but_says_the_mission_is_on_board() -> None:
    with (
        PymavlinkVehicle(refuse={MissionType.FENCE: MAV_MISSION_NO_SPACE}) as vehicle,
        MavlinkLink(vehicle.url) as link,
    ):
        link.wait_heartbeat(5.0)
        with pytest.raises(TransferError) as caught:
            upload_mission(link, paper_mission(), timing=FAST)
    assert str(caught.value).startswith(
        "the mission was uploaded and verified, but the geofence was not: vehicle refused "
        "the geofence upload: MAV_MISSION_NO_SPACE ("
    )
    assert caught.value.exit_code == 1
    assert len(vehicle.server.lists[MissionType.MISSION]) == 20


@pytest.mark.slow
def test_the_deprecated_mission_request_is_answered() -> None:
    server = MissionServer(timing=Timing(item_timeout_s=0.1), legacy_requests=True)
    with PymavlinkVehicle(server=server) as vehicle, MavlinkLink(vehicle.url) as link:
        link.wait_heartbeat(5.0)
        report = upload_mission(link, paper_mission(), timing=FAST)
    assert report.verified
    sent = paper_mission().items
    assert [over_the_wire(i) for i in sent] == list(vehicle.server.lists[MissionType.MISSION])


@pytest.mark.slow
def test_signed_upload_to_a_vehicle_that_checks_signatures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from mission_planner.mission.formats import write_mission

    source = write_mission(paper_mission(), tmp_path / "paper.plan")
    with PymavlinkVehicle(signing_key=signing_key("uavplan test key")) as vehicle:
        code = uavplan(monkeypatch, "upload", str(source), "--connect", vehicle.url,
                       "--signing-key", "uavplan test key", *FAST_FLAGS)  # fmt: skip
        assert code == 0, capsys.readouterr().err
        assert "verified" in capsys.readouterr().out
        assert len(vehicle.server.lists[MissionType.MISSION]) == 20
        assert vehicle.link.stats.bad_signature == 0

        # Unsigned: the vehicle drops every message of ours, so nothing is acknowledged.
        vehicle.server.lists[MissionType.MISSION] = ()
        with MavlinkLink(vehicle.url) as link:
            link.wait_heartbeat(5.0)  # its signed heartbeats still parse here
            with pytest.raises(TransferTimeout, match="did not answer MISSION_COUNT"):
                upload_mission(link, paper_mission(), timing=Timing(timeout_s=0.1, attempts=1))
        assert vehicle.link.stats.bad_signature > 0
        assert vehicle.server.lists[MissionType.MISSION] == ()

        # Wrong key: its heartbeats fail our check, and the message says so.
        with (
            MavlinkLink(vehicle.url, signing_key=signing_key("wrong")) as link,
            pytest.raises(NoHeartbeat, match="check --signing-key"),
        ):
            link.wait_heartbeat(1.5)


@pytest.mark.slow
def test_a_vehicle_that_acknowledges_a_partial_upload_is_caught() -> None:
    class Hasty(MissionServer):
        """Acknowledges after the first item: the 'half-uploaded mission' failure."""

        def _handle(self, message, now):  # type: ignore[no-untyped-def]
            replies = super()._handle(message, now)
            if self._incoming is not None and self._incoming.items:
                self._incoming = None
                return [MissionAck(result=0)]
            return replies

    with PymavlinkVehicle(server=Hasty()) as vehicle, MavlinkLink(vehicle.url) as link:
        link.wait_heartbeat(5.0)
        with pytest.raises(ProtocolViolation, match="only 1 of 20 items"):
            upload_mission(link, paper_mission(), timing=FAST)
    assert vehicle.server.uploads_completed == 0


def test_errors_are_user_errors_with_exit_1() -> None:
    for kind in (TransferError, TransferTimeout, MissionRefused, VerifyMismatch, NoHeartbeat):
        assert issubclass(kind, UserError) and kind.exit_code == 1
